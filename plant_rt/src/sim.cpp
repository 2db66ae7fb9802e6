#include "clutch_hil/plant/sim.hpp"

#include <algorithm>
#include <cmath>

namespace clutch_hil::plant {

PlantSim::PlantSim(const PlantParams& params, uint64_t seed) : p_(params), rng_(seed) {
  validate(p_);
  // p_.oil is the oil of the shift in progress: the hydraulics, the frames and the truth
  // read it from there.
  p_.oil.temperature_c = oil_temperature_of_repetition_c(p_, 0);
  shift_.oil_temperature_c = p_.oil.temperature_c;
  const State scales = state_scales(p_);
  std::vector<double> abs_tol(scales.begin(), scales.end());
  for (double& a : abs_tol) a *= p_.integrator.abs_tol_scale;
  integ_ = std::make_unique<CvodeIntegrator>(
      ix::kSize, root::kCount,
      [this](double t, const double* y, double* ydot) {
        State xs, f;
        std::copy(y, y + ix::kSize, xs.begin());
        derivatives(xs, inputs_at(t), p_, modes_, f);
        std::copy(f.begin(), f.end(), ydot);
      },
      [this](double t, const double* y, double* g) {
        State xs;
        std::copy(y, y + ix::kSize, xs.begin());
        std::array<double, root::kCount> gs;
        root_functions(xs, inputs_at(t), p_, modes_, gs);
        std::copy(gs.begin(), gs.end(), g);
      },
      p_.integrator.rel_tol, abs_tol, p_.integrator.max_step_s);
  delay_ticks_onc_ = static_cast<size_t>(std::lround(p_.onc.vfs_delay_s / p_.tick_s));
  delay_ticks_ofg_ = static_cast<size_t>(std::lround(p_.ofg.vfs_delay_s / p_.tick_s));
  delay_onc_.assign(delay_ticks_onc_ + 1, 0.0);
  delay_ofg_.assign(delay_ticks_ofg_ + 1, 0.0);
  s_turbine_ = make_speed_sensor(p_.sensors, rng_);
  s_output_ = make_speed_sensor(p_.sensors, rng_);
  s_wheel_ = make_speed_sensor(p_.sensors, rng_);
  s_engine_ = make_speed_sensor(p_.sensors, rng_);
  // Until a controller speaks, the off-going clutch is held applied at line pressure.
  cmd_ofg_ = p_.oil.line_pressure_pa;
  std::fill(delay_ofg_.begin(), delay_ofg_.end(), cmd_ofg_);
  reset_vehicle();
}

double PlantSim::pedal() const { return phase_ == SequencePhase::kDone ? 0.0 : p_.sequence.pedal; }

Inputs PlantSim::inputs() const {
  return Inputs{hold_onc_[1], hold_ofg_[1], pedal()};
}

// Within a tick the delayed command moves linearly from the previous tick's value to this
// one's (first-order hold, as the solenoid driver's current slews): the right-hand side
// stays continuous in time, so CVODE need not restart at every command change.
Inputs PlantSim::inputs_at(double t) const {
  const double w = std::clamp((t - tick_start_s_) / p_.tick_s, 0.0, 1.0);
  const double onc = hold_onc_[0] + w * (hold_onc_[1] - hold_onc_[0]);
  const double ofg = hold_ofg_[0] + w * (hold_ofg_[1] - hold_ofg_[0]);
  return Inputs{onc, ofg, pedal()};
}

void PlantSim::set_command(double onc_pa, double ofg_pa) {
  cmd_onc_ = std::isfinite(onc_pa) ? onc_pa : 0.0;
  cmd_ofg_ = std::isfinite(ofg_pa) ? ofg_pa : 0.0;
}

int PlantSim::gear_engaged() const {
  if (modes_.ofg == FrictionMode::kLocked) return 1;
  if (modes_.onc == FrictionMode::kLocked) return 2;
  return 14;
}

Outputs PlantSim::truth() const { return outputs(x_, inputs(), p_, modes_); }

// Vehicle at the start speed in 1st gear, engine at its converter equilibrium, OFG applied
// at its current command, ONC released with its feed line drained (as after a long time
// released).
void PlantSim::reset_vehicle() {
  const DrivelineParams& d = p_.driveline;
  State x{};
  x[ix::kWheel] = p_.sequence.start_speed_mps / d.wheel_radius_m;
  x[ix::kOutput] = d.final_drive * x[ix::kWheel];
  x[ix::kTurbine] = d.ratio_1 * x[ix::kOutput];
  // Engine speed where engine torque balances pump torque (bisection; monotone here).
  double lo = x[ix::kTurbine], hi = 700.0;
  for (int i = 0; i < 80; ++i) {
    const double mid = 0.5 * (lo + hi);
    const double net = engine_torque_nm(pedal(), mid, d) - pump_torque_nm(mid, x[ix::kTurbine], d);
    (net > 0 ? lo : hi) = mid;
  }
  x[ix::kEngine] = 0.5 * (lo + hi);
  // Shaft pre-twisted to the torque of steady acceleration in 1st gear (output side and
  // vehicle accelerating together), so a shift does not start with a driveline wind-up:
  //   T_s = (r1 T_t + a T_road) / (1 + a r_fd),  a = (J_o + J_t r1^2) r_fd / J_v
  const double v = p_.sequence.start_speed_mps;
  const double road = d.wheel_radius_m * (d.vehicle_mass_kg * 9.81 * (d.rolling_coeff + d.grade) +
                                          0.5 * d.air_density_kgpm3 * d.drag_area_m2 * v * v);
  const double w_t = x[ix::kTurbine], w_e = x[ix::kEngine];
  const double sr = w_t / std::max(w_e, 1.0);
  const double tr = sr < d.tc_coupling_sr ? d.tc_stall_torque_ratio - (d.tc_stall_torque_ratio - 1.0) * sr / d.tc_coupling_sr : 1.0;
  const double t_t = tr * pump_torque_nm(w_e, w_t, d);
  const double j_v = d.vehicle_mass_kg * d.wheel_radius_m * d.wheel_radius_m;
  const double a = (d.output_inertia_kgm2 + d.turbine_inertia_kgm2 * d.ratio_1 * d.ratio_1) * d.final_drive / j_v;
  const double t_s = (d.ratio_1 * t_t + a * road) / (1.0 + a * d.final_drive);
  x[ix::kTwist] = t_s / d.shaft_stiffness_nmprad;
  const ClutchParams& onc = p_.onc;
  x[ix::kOncSupply] = 0;
  x[ix::kOncX] = onc.x_max_m;
  x[ix::kOncVolume] = chamber_capacity_m3(onc, onc.x_max_m) - onc.drainable_m3;
  const ClutchParams& ofg = p_.ofg;
  const double p_ofg = std::clamp(cmd_ofg_, 0.0, p_.oil.line_pressure_pa);
  x[ix::kOfgSupply] = p_ofg;
  const bool ofg_stroked = p_ofg * ofg.area_m2 > ofg.f0_n + ofg.k_iso_npm * ofg.x_free_m;
  x[ix::kOfgX] = ofg_stroked ? 0.0 : ofg.x_max_m;
  x[ix::kOfgVolume] = volume_for_pressure_m3(ofg, x[ix::kOfgX], p_ofg);
  for (size_t i = ix::kWorkEngine; i <= ix::kWorkRoad; ++i) x[i] = 0;
  // Work integrals restart at each reset.
  modes_ = Modes{};
  modes_.ofg_piston = ofg_stroked ? PistonMode::kPlates : PistonMode::kRest;
  modes_.ofg = ofg_stroked ? FrictionMode::kLocked : FrictionMode::kSlip;
  std::fill(delay_onc_.begin(), delay_onc_.end(), cmd_onc_);
  hold_onc_ = {cmd_onc_, cmd_onc_};
  hold_ofg_ = {delay_ofg_.front(), delay_ofg_.front()};
  settle_modes(x, modes_, inputs(), p_);
  x_ = x;
  integ_->reinit(t_, x_.data());
  // The bench teleports the vehicle to its start condition as if it had been driving
  // there in steady acceleration; an observer would have converged on such a drive, so
  // it starts from the true twist (its validity flag still waits for the settle time).
  observer_ = TorqueObserverState{};
  observer_.initialised = true;
  observer_.twist_rad = x_[ix::kTwist];
  observer_.wheel_filtered_radps = x_[ix::kWheel];
  observer_.torque_filtered_nm = d.shaft_stiffness_nmprad * x_[ix::kTwist];
  {
    const double j_v = d.vehicle_mass_kg * d.wheel_radius_m * d.wheel_radius_m;
    observer_.wheel_accel_radps2 = (d.final_drive * observer_.torque_filtered_nm - road) / j_v;
  }
}

void PlantSim::update_sensors(const State& before, double t0) {
  update_speed_sensor(s_turbine_, t0, t_, before[ix::kTurbine], x_[ix::kTurbine], p_.sensors, rng_);
  update_speed_sensor(s_output_, t0, t_, before[ix::kOutput], x_[ix::kOutput], p_.sensors, rng_);
  update_speed_sensor(s_wheel_, t0, t_, before[ix::kWheel], x_[ix::kWheel], p_.sensors, rng_);
  update_speed_sensor(s_engine_, t0, t_, before[ix::kEngine], x_[ix::kEngine], p_.sensors, rng_);
  sensors_.turbine_radps = s_turbine_.measured_radps;
  sensors_.output_radps = s_output_.measured_radps;
  sensors_.wheel_radps = s_wheel_.measured_radps;
  sensors_.engine_radps = s_engine_.measured_radps;
  sensors_.turbine_valid = s_turbine_.valid;
  sensors_.output_valid = s_output_.valid;
  sensors_.wheel_valid = s_wheel_.valid;
  const auto obs = update_torque_observer(observer_, p_.tick_s, sensors_.output_radps, speed_age_s(s_output_, t_),
                                          sensors_.wheel_radps, speed_age_s(s_wheel_, t_), p_.driveline, p_.sensors, rng_);
  sensors_.observer_torque_nm = obs.torque_nm;
  sensors_.observer_valid = obs.valid;
  sensors_.observer_quality = obs.quality;
  sensors_.engine_torque_nm = engine_torque_estimate_nm(truth().engine_torque_nm, p_.sensors, rng_);
}

void PlantSim::step() {
  // The VFS delay line moves one tick: the command of `delay` ticks ago acts now.
  hold_onc_[0] = delay_onc_.front();
  hold_ofg_[0] = delay_ofg_.front();
  delay_onc_.push_back(cmd_onc_);
  delay_onc_.pop_front();
  delay_ofg_.push_back(cmd_ofg_);
  delay_ofg_.pop_front();
  hold_onc_[1] = delay_onc_.front();
  hold_ofg_[1] = delay_ofg_.front();
  tick_start_s_ = t_;
  const State before = x_;
  const double t0 = t_;
  ++tick_;
  const double t1 = static_cast<double>(tick_) * p_.tick_s;
  if (phase_ == SequencePhase::kResetting) {
    // The bench holds the vehicle at its start condition while it resets.
    t_ = t1;
    reset_vehicle();
    if (t_ - phase_start_s_ >= p_.sequence.reset_s - 1e-12) {
      phase_ = SequencePhase::kDriving;
      phase_start_s_ = t_;
      shift_.start_s = t_;
    }
  } else {
    // A mode switch at t, from an event or the tick's-end check: counted, and the
    // off-going clutch's breakaway into the speed change recorded as the shift's truth,
    // from locked or by a reversal of a forward slip. Why not its first slip: a baseline
    // shift whose off-going clutch lets go before the on-coming one has the torque flares
    // ~2 rad/s for ~20 ms and re-locks, 60-70 ms before the speed change (nominal, 25 %,
    // 2 of 30 shifts), and read from there its speed change and tie-up were 60 ms off.
    auto switched = [&](const Modes& before_modes, double t) {
      if (!(modes_ == before_modes)) ++mode_switches_;
      const bool slipping = modes_.ofg == FrictionMode::kSlip;
      if (before_modes.ofg == FrictionMode::kLocked && slipping && shift_.ofg_first_slip_s < 0) shift_.ofg_first_slip_s = t;
      const bool was_changing = before_modes.ofg == FrictionMode::kSlip && before_modes.ofg_dir < 0;
      if (slipping && modes_.ofg_dir < 0 && !was_changing && shift_.ofg_release_s < 0) shift_.ofg_release_s = t;
    };
    integ_->advance(t1, [&](double t, double* y, const int* roots) {
      State xs;
      std::copy(y, y + ix::kSize, xs.begin());
      const Modes before_modes = modes_;
      const EventResult ev = apply_events(xs, modes_, inputs_at(t), p_, roots);
      switched(before_modes, t);
      if (ev.onc_reached_xfree && shift_.t23_s < 0) shift_.t23_s = t;
      if (ev.onc_reached_plates && shift_.t34_s < 0) shift_.t34_s = t;
      if (ev.onc_locked_up && shift_.lockup_s < 0) shift_.lockup_s = t;
      std::copy(xs.begin(), xs.end(), y);
    });
    t_ = t1;
    std::copy(integ_->y(), integ_->y() + ix::kSize, x_.begin());
    const Modes before_check = modes_;
    if (release_overloaded_locks(x_, modes_, inputs_at(t_), p_)) {
      switched(before_check, t_);
      integ_->reinit(t_, x_.data());
    }
    const bool timed_out = phase_ == SequencePhase::kDriving && t_ - phase_start_s_ > p_.sequence.shift_timeout_s;
    if (phase_ == SequencePhase::kDriving && (modes_.onc == FrictionMode::kLocked || timed_out)) {
      shift_.timed_out = timed_out;
      phase_ = SequencePhase::kSettling;
      phase_start_s_ = t_;
    } else if (phase_ == SequencePhase::kSettling && t_ - phase_start_s_ >= p_.sequence.settle_s - 1e-12) {
      finished_.push_back(shift_);
      const int next = shift_.index + 1;
      shift_ = ShiftTruth{};
      shift_.index = next;
      phase_start_s_ = t_;
      if (next >= p_.sequence.repetitions) {
        phase_ = SequencePhase::kDone;
      } else {
        phase_ = SequencePhase::kResetting;
        p_.oil.temperature_c = oil_temperature_of_repetition_c(p_, next);
        shift_.oil_temperature_c = p_.oil.temperature_c;
        reset_vehicle();
      }
    }
  }
  update_sensors(before, t0);
}

}  // namespace clutch_hil::plant
