#include "clutch_hil/controller/shift_controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace clutch_hil::controller {

const char* to_string(Phase p) {
  switch (p) {
    case Phase::kIdle: return "idle";
    case Phase::kBoost: return "boost";
    case Phase::kStroke: return "stroke";
    case Phase::kTorque: return "torque_phase";
    case Phase::kInertia: return "inertia_phase";
    case Phase::kLockUp: return "lock_up";
    case Phase::kAborted: return "aborted";
    case Phase::kSettle: return "settle";
  }
  return "?";
}

ControllerState initial_controller_state(const ControllerParams& p, double t_s) {
  ControllerState s;
  s.est = initial_estimator_state(p.model, t_s);
  s.phase_start_s = t_s;
  s.theta1.p_s_pa = estimated_stroke_pressure_pa(p.model);
  s.ofg_cmd_pa = p.line_pa;
  return s;
}

namespace {

// Torque the isolation spring alone gives at full compression (x = 0): above it, Region 4.
double region3_ceiling_nm(const ControllerParams& p, double slip_radps) {
  return p.onc_map.mu_at(slip_radps) * p.onc_map.radius_m * p.onc_map.faces * p.model.k_iso_npm * p.model.x_free_m;
}

// The shift's turbine torque, frozen at its start, is well below Region 3's ceiling (by
// more than margin_nm): the on-coming clutch takes it in Region 3 and the off-going one
// creeps loose before the plates (15 % pedal). Neither the speed change's plan nor the full
// Region-3 drive applies there, each by its own margin (ClosedLoopParams::
// speed_change_plan_margin_nm, region3_drive_below_ceiling_margin_nm).
bool below_region3_ceiling(const ControllerState& s, const ControllerParams& p, double slip_radps, double margin_nm) {
  return std::max(0.0, s.turbine_torque_ref_nm) <= region3_ceiling_nm(p, slip_radps) - margin_nm;
}

bool shifting(Phase ph) { return ph >= Phase::kBoost && ph <= Phase::kLockUp; }

double bounded_margin_pa(const Region3DriveCell* c, const ClosedLoopParams& p) {
  const double bound = std::max(0.0, p.region3_drive_pa);
  return !c || c->margin_pa < 0 ? bound : std::min(c->margin_pa, bound);
}

// Index of the cell nearest oil_c within band_c (a cell of any oil at distance 0), -1: none.
int cell_index(const std::vector<Region3DriveCell>& cells, double oil_c, double band_c) {
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < cells.size(); ++i) {
    const double d = std::isnan(cells[i].oil_c) ? 0.0 : std::abs(oil_c - cells[i].oil_c);
    if (d <= band_c && d < best_d) best = static_cast<int>(i), best_d = d;
  }
  return best;
}

// The Region-3 drive's floor under the on-coming command (closed_loop.hpp,
// region3_drive_pa); 0 where it does not apply. Marks the shift as driven where it does.
double region3_drive_floor_pa(ControllerState& s, const ControllerParams& p, double slip_radps) {
  const Region3DriveCell* cell = region3_drive_cell(s.theta1, s.shaper.oil_temp_c, p.loops);
  double margin_pa = bounded_margin_pa(cell, p.loops);
  if (below_region3_ceiling(s, p, slip_radps, p.loops.region3_drive_below_ceiling_margin_nm))
    margin_pa = std::min(margin_pa, std::max(0.0, p.loops.region3_drive_below_ceiling_pa));
  const bool over_boosted = s.shaper.boost_end_s > s.detector.t23_s + p.loops.region3_drive_over_boost_s;
  const bool on = margin_pa > 0 && p.shaper.adaptive && cell && cell->trusted && s.detector.t23_s >= 0 &&
                  s.detector.t34_s < 0 && s.est.t34_s < 0 && !over_boosted;
  if (!on) return 0.0;
  const double floor_pa = p.onc_map.pressure_for(region3_ceiling_nm(p, slip_radps), slip_radps) + margin_pa;
  if (!s.region3_drive_started && p.loops.region3_drive_after_release_s > 0) {
    const double release_s = s.t_inertia_start_s >= 0 ? s.t_inertia_start_s : s.t_torque_start_s + p.loops.torque_phase_s;
    const double earliest_s = release_s + p.loops.region3_drive_after_release_s;
    const double t34_s = model_t34_forecast_s(s.est, floor_pa, s.shaper.oil_temp_c, p.dt_s, earliest_s - s.est.t_s, p.model);
    if (t34_s >= 0 && t34_s < earliest_s) {
      // Too soon driven; but if the piston on the shift's own command would be there as soon,
      // holding the floor off only makes the step at the plates smaller.
      const double undriven_s =
          p.loops.region3_drive_wait_checks_undriven
              ? model_t34_forecast_s(s.est, s.onc_cmd_pa, s.shaper.oil_temp_c, p.dt_s, earliest_s - s.est.t_s, p.model)
              : -1;
      if (undriven_s < 0 || undriven_s >= earliest_s) return 0.0;  // not yet
    }
  }
  s.region3_drive_started = true;
  s.current.region3_driven = true;
  s.current.region3_drive_margin_pa = margin_pa;
  return floor_pa;
}

}  // namespace

const Region3DriveCell* region3_drive_cell(const Theta1& th, double oil_temp_c, const ClosedLoopParams& p) {
  const int i = cell_index(th.region3_drive_cells, oil_temp_c, p.region3_drive_oil_band_c);
  return i < 0 ? nullptr : &th.region3_drive_cells[i];
}

double region3_drive_margin_pa(const Theta1& th, double oil_temp_c, const ClosedLoopParams& p) {
  return bounded_margin_pa(region3_drive_cell(th, oil_temp_c, p), p);
}

bool region3_drive_trusted(const Theta1& th, double oil_temp_c, const ClosedLoopParams& p) {
  const Region3DriveCell* c = region3_drive_cell(th, oil_temp_c, p);
  return c && c->trusted;
}

Theta1 learn_region3_drive(const Theta1& th, const ShiftSummary& m, const ClosedLoopParams& p) {
  Theta1 n = th;
  std::vector<Region3DriveCell>& cells = n.region3_drive_cells;
  const double cell_c = p.region3_drive_cell_c;
  Region3DriveCell c;
  if (const int i = cell_index(cells, m.oil_temp_c, cell_c); i >= 0) {
    c = cells[i];
    cells.erase(cells.begin() + i);
  } else if (!cells.empty()) {
    // A new oil: no trust yet, but the margin starts from the nearest oil's. What the margin
    // learns is how hard this plant's piston may be driven by the model through Region 3,
    // whose length the oil does not change.
    auto nearest = std::min_element(cells.begin(), cells.end(), [&](const Region3DriveCell& x, const Region3DriveCell& y) {
      return std::abs(m.oil_temp_c - x.oil_c) < std::abs(m.oil_temp_c - y.oil_c);
    });
    c.margin_pa = nearest->margin_pa;
  }
  const double miss_s = m.t34_hat_s - m.t34_s;  // > 0: the plates came before the model said
  const bool held = !m.aborted && m.t34_s >= 0 && m.t34_hat_s >= 0 && std::abs(miss_s) <= p.region3_drive_trust_s;
  if (m.region3_driven && !m.aborted && m.t34_s >= 0) {
    // Only a driven piston that beat the model to the plates says the drive was too hard.
    // A t34 read after the model's is a slower piston or a tie-up: the off-going clutch,
    // still holding at the plates, breaks away late and t34 is read at its breakaway. With
    // the symmetric rule such reads lowered the margin, and the runs on x_free -10 % that
    // they had lowered (60-86 kPa, median of shifts 10-29) tied up 2.6-4.1 ms at the run's
    // median, 5-11 of those 20 shifts over 4 ms, while the adapter followed the late reads
    // (the model 3-6 ms after the true t34); runs held at 100 kPa had none over 4 ms.
    // Traced, one shift of each: 80 kPa, plates 42 ms after the release, the on-coming
    // clutch's step 80 N m against the off-going one's ~20, a 7 ms tie-up; 100 kPa, 50 ms,
    // 94 N m, none. Which of the two (the step or the later plates) frees it is not
    // separated: held at 60 / 70 kPa from a calibrated start, the driven shifts tie up 1.3 /
    // 1.9 ms (median, 2 seeds x 14 shifts) against 1.1 at 100 kPa.
    const double margin = bounded_margin_pa(&c, p);
    // An early miss alone is more often the breakaway's read than the piston's (closed_loop.hpp,
    // region3_drive_confirm): the margin waits for the next driven shift in this oil to agree.
    const bool early = !held && (miss_s > 0 || m.t34_hat_s < 0);
    c.early_misses = early ? c.early_misses + 1 : 0;
    if (held) c.margin_pa = std::min(margin + p.region3_drive_step_up_pa, std::max(0.0, p.region3_drive_pa));
    else if (early && c.early_misses >= std::max(1, p.region3_drive_confirm)) {
      c.margin_pa = std::max(0.0, margin - p.region3_drive_step_down_pa);
      c.early_misses = 0;
    }
  }
  c.trusted = held;
  c.oil_c = m.oil_temp_c;
  // The cell follows its oil; another it now overlaps says less recent things about it.
  std::erase_if(cells, [&](const Region3DriveCell& x) { return std::isnan(x.oil_c) || std::abs(x.oil_c - c.oil_c) <= cell_c; });
  cells.push_back(c);
  if (cells.size() > kRegion3DriveCells) cells.erase(cells.begin());
  return n;
}

namespace {

// The torque phase's on-coming command: the Region-4 feed-forward of the torque ramp plus
// the PI on its error, never below the last stroke command (the piston must keep stroking
// until it carries torque; a dip here stalls it in Region 3) nor the Region-3 drive's floor.
double torque_phase_onc_pa(ControllerState& s, const ControllerParams& p, double tt_nm, double t_s, double slip_radps,
                           double dt) {
  const double frac = std::min(1.0, (t_s - s.t_torque_start_s) / p.loops.torque_phase_s);
  const double target = tt_nm * frac;
  const double ff = p.onc_map.pressure_for(target, slip_radps);
  const double fb = s.torque_pi.step(target - s.onc_torque_est_nm, dt, p.loops.kp_torque_papnm, p.loops.ki_torque_papnms,
                                     -300e3, 300e3);
  const TorquePiWait w = p.loops.torque_pi_waits_for_contact;
  if (s.detector.t23_s < 0 && (w == TorquePiWait::kAlways || (w == TorquePiWait::kAfterApproach && s.shaper.approach)))
    s.torque_pi.integral = 0;
  const double floor = std::max(s.stroke_floor_pa, region3_drive_floor_pa(s, p, slip_radps));
  return std::clamp(std::max(ff + fb, floor), 0.0, p.line_pa);
}

// Where the turbine torque estimate did not clear the ceiling's margin the ceiling
// crossing decides, unless the off-going clutch is seen let go at the plates (a steep
// breakaway, BreakawayParams::steep_radps2). Watched on past the crossing: where the
// clutch held to the plates the torque estimate crosses the ceiling only after them
// (traced: 4-13 ms), before the breakaway is significant, and the breakaway is the
// better mark.
bool breakaway_watched(const ControllerState& s, const ControllerParams& p) {
  return !s.breakaway_decides_t34 && !s.current.torque_phase_to_plates && p.t34_from_breakaway &&
         p.breakaway.steep_radps2 > 0;
}

// t34 read and no longer watched for (a steep breakaway still looked for past a provisional
// one, or past the ceiling crossing's read): from then on the off-going clutch, once seen
// slipping, is taken as dragging on its slow drain (ClosedLoopParams::ofg_drag_ff).
bool t34_settled(const ControllerState& s, const ControllerParams& p) {
  const bool watching = breakaway_watched(s, p) && (s.breakaway.t34_s < 0 || s.breakaway.provisional);
  return s.detector.t34_s >= 0 && !watching && !s.breakaway.provisional;
}

// The on-coming clutch keeps the torque phase's law into the inertia phase for
// loops.torque_law_min_s after the torque phase began (closed_loop.hpp).
bool torque_law_holds(const ControllerState& s, const ControllerParams& p, double t_s) {
  return s.phase == Phase::kTorque ||
         (s.phase == Phase::kInertia && t_s - s.t_torque_start_s < p.loops.torque_law_min_s);
}

// The detector finds t23 itself (hinge) unless the onset test runs in this shift; the
// test ends with the torque phase (its model is 1st gear's), and should an aborted or
// odd shift leave it without an onset by then, the hinge still has every sample.
DetectorParams detector_params(const ControllerState& s, const ControllerParams& p) {
  DetectorParams d = p.detector;
  if (s.onset.ready && s.phase < Phase::kInertia) d.t23_from_hinge = false;
  if (s.breakaway_decides_t34) d.t34_from_ceiling = false;
  return d;
}

// t34 of a torque phase run on to the plates, read once the on-coming torque estimate is past
// the ceiling: where the line through the last samples crosses it, less the observer's lag.
double to_plates_t34_s(const DetectorState& d, const DetectorParams& dp, double ceiling_nm, double now_s) {
  return std::max(d.t23_s, ceiling_crossing_s(d, ceiling_nm, now_s, dp) - dp.torque_phase_lag_s);
}

void finish(ControllerState& s, const ControllerInputs& in, bool aborted, const std::string& why, const ControllerParams& p) {
  ShiftSummary& m = s.current;
  if (aborted) {
    m.f0_fit.why = "shift aborted";
  } else if (s.detector.t34_s < 0) {
    m.f0_fit.why = "no t34 detected";
  } else {
    m.f0_fit = identify_f0(s.inertia, p.driveline, p.onc_map, p.f0_ident);
  }
  s.inertia.clear();
  m.aborted = aborted;
  m.abort_reason = why;
  m.t23_hat_s = s.est.t23_s < 0 ? -1 : s.est.t23_s - m.start_s;
  m.t34_hat_s = s.est.t34_s < 0 ? -1 : s.est.t34_s - m.start_s;
  m.t23_declared_s = s.detector.t23_s < 0 ? -1 : s.detector.t23_s - m.start_s;
  // The record's t23 is the refined onset where there is one (onset_glr.hpp); the control
  // acted on the declared one.
  m.t23_s = s.detector.t23_s >= 0 && s.onset.refined_s >= 0 ? s.onset.refined_s - p.onset.refine_lag_s - m.start_s
                                                             : m.t23_declared_s;
  m.t34_s = s.detector.t34_s < 0 ? -1 : s.detector.t34_s - m.start_s;
  m.boost_time_s = s.shaper.boost_end_s < 0 ? in.t_s - m.start_s : s.shaper.boost_end_s - m.start_s;
  m.stroke_pressure_pa = s.shaper.p_s_cmd_pa;
  m.fill_overdue = s.shaper.overdue;
  m.converged_p_s_pa = s.shaper.converged_p_s_pa;
  m.fill_delay_s = m.t23_s;
  if (!aborted) m.shift_time_s = in.t_s - m.start_s;
  s.summary_ready = true;
  s.phase = aborted ? Phase::kAborted : Phase::kSettle;
  s.phase_start_s = in.t_s;
}

// The fault bits of this tick's inputs (TCU_Status.FaultFlags); latched bits are kept.
uint16_t judge_inputs(ControllerState& s, const ControllerInputs& in, const ControllerParams& p) {
  uint16_t faults = 0;
  if (!in.speeds_fresh) faults |= fault::kSpeedsStale;
  if (!in.observer_fresh) faults |= fault::kObserverStale;
  if (!in.engine_fresh) faults |= fault::kEngineStale;
  if (!in.status_fresh) faults |= fault::kStatusStale;
  if (in.observer_fresh && !in.observer_valid) faults |= fault::kObserverInvalid;
  const uint64_t new_corrupt = in.corrupt_frames - std::min(in.corrupt_frames, s.corrupt_seen);
  s.corrupt_seen = in.corrupt_frames;
  if (new_corrupt >= p.corrupt_burst) faults |= fault::kCorruptFrames;
  s.faults = faults | (s.faults & (fault::kStoreRefused | fault::kShiftTimeout | fault::kStoreWriteFailed));
  return faults;
}

// A shift in progress is abandoned to the safe state on stale, missing or corrupt input.
void abort_on_bad_input(ControllerState& s, const ControllerInputs& in, uint16_t faults, const ControllerParams& p) {
  if (!shifting(s.phase)) return;
  std::string why;
  if (!in.speeds_fresh) why = "stale or missing TCM_Speeds";
  else if (!in.observer_fresh) why = "stale or missing TCM_TorqueObs";
  else if (!in.engine_fresh) why = "stale or missing ECM_Engine";
  else if (faults & fault::kCorruptFrames) why = "burst of corrupt frames";
  else if (!in.observer_valid && s.phase < Phase::kInertia) why = "torque observer not valid";
  else if (in.t_s - s.current.start_s > p.max_shift_s) {
    why = "shift did not lock up in time";
    s.faults |= fault::kShiftTimeout;
  }
  if (!why.empty()) finish(s, in, true, why, p);
}

ControllerOutputs outputs_of(const ControllerState& s) {
  ControllerOutputs out;
  out.onc_pa = s.onc_cmd_pa;
  out.ofg_pa = s.ofg_cmd_pa;
  out.phase = s.phase;
  out.region = s.est.region;
  out.faults = s.faults;
  out.current_gear = s.phase == Phase::kSettle ? 2 : 1;
  out.target_gear = shifting(s.phase) || s.phase == Phase::kSettle ? 2 : 1;
  return out;
}

}  // namespace

ControllerOutputs controller_step(ControllerState& s, const ControllerInputs& in, const ControllerParams& p) {
  const double dt = p.dt_s;
  s.summary_ready = false;
  // Time is the plant's (its periods): a call at a time already seen (the TCU's watchdog
  // while no frame arrives) only judges the inputs and may abandon the shift; every
  // dynamic state advances once per period, so a replayed bus log reproduces the trace.
  if (s.time_seen && in.t_s <= s.last_t_s) {
    const uint16_t faults = judge_inputs(s, in, p);
    abort_on_bad_input(s, in, faults, p);
    if (s.phase == Phase::kAborted) {
      s.onc_cmd_pa = 0;
      s.ofg_cmd_pa = p.line_pa;
    }
    return outputs_of(s);
  }
  s.time_seen = true;
  s.last_t_s = in.t_s;
  // Accelerations from the speeds for the inertia terms of the torque estimate: a filtered
  // derivative (40 ms), since the edge-timed speeds are noisy tick to tick.
  if (in.speeds_fresh) {
    auto filt = [&](double& a, double& prev, double w) {
      if (prev != 0) a += dt / 0.040 * ((w - prev) / dt - a);
      prev = w;
    };
    filt(s.a_t, s.prev_turbine, in.turbine_radps);
    filt(s.a_o, s.prev_output, in.output_radps);
    if (!shifting(s.phase)) {
      s.a_t_slow += dt / p.turbine_torque_tau_s * (s.a_t - s.a_t_slow);
      s.a_o_slow += dt / p.turbine_torque_tau_s * (s.a_o - s.a_o_slow);
    }
  }
  const uint16_t faults = judge_inputs(s, in, p);

  // The bench resets the vehicle to 1st between shifts: start over.
  if (in.sequence_reset) {
    if (shifting(s.phase)) finish(s, in, true, "bench reset during the shift", p);
    s.phase = Phase::kIdle;
    s.est = initial_estimator_state(p.model, in.t_s);
    s.armed = true;
    s.onc_cmd_pa = 0;
    s.ofg_cmd_pa = p.line_pa;
    return {s.onc_cmd_pa, s.ofg_cmd_pa, s.phase, s.est.region, s.faults, 1, 1};
  }

  s.est = estimator_step(s.est, s.onc_cmd_pa, in.oil_temp_c, dt, p.model);
  // The driveline observer's model holds while 1st gear does: between the reset to 1st and
  // the end of the torque phase. It starts again from the measurements after each reset.
  // The zero-torque twin feeds the onset test through the fill and, once t23 is declared,
  // its refinement, which wants the shape's whole window after the onset: where the
  // torque phase's law outlasts the phase (loops.torque_law_min_s) it runs on with it, the
  // off-going clutch still holding 1st gear (to about t34).
  {
    const bool first_gear = s.phase == Phase::kIdle || s.phase == Phase::kBoost || s.phase == Phase::kStroke ||
                            s.phase == Phase::kTorque || s.t34_crossing_pending;
    const bool measured = in.speeds_fresh && in.engine_fresh && in.observer_fresh;
    const bool model_holds = p.use_driveline_observer && !in.sequence_reset && in.gear_engaged == 1 && measured;
    const DrivelineObserverInputs oi{in.engine_radps,    in.output_radps,       in.turbine_radps,
                                     in.wheel_radps,     in.engine_torque_nm,   in.observer_torque_nm};
    if (!model_holds || !first_gear) {
      s.driveline.initialised = false;
    } else {
      s.driveline = s.driveline.initialised
                        ? driveline_observer_step(s.driveline, oi, s.phase == Phase::kIdle, dt, p.driveline, p.observer)
                        : driveline_observer_init(oi, p.driveline, p.observer);
    }
    // The zero-torque twin's model also needs the on-coming clutch on the torque phase's law
    // (the onset's calibrated shape is its torque rise under that law).
    // In a torque phase run on to the plates the law holds past the point where Region 3's
    // ceiling bends the rise, and the calibrated shape with it: there the refinement's
    // samples end where they would in a phase on its clock (traced at 40 % pedal: refined
    // t23 17-25 ms late). An onset not yet declared is still looked for (the phase waits
    // for it).
    const bool past_shape = s.current.torque_phase_to_plates && s.detector.t23_s >= 0 &&
                            in.t_s - s.t_torque_start_s >= p.loops.torque_law_min_s;
    const bool onc_law = (first_gear || torque_law_holds(s, p, in.t_s)) && !past_shape;
    if (shifting(s.phase) && s.zero_torque.initialised && (s.detector.t23_s < 0 || onset_glr_refining(s.onset, p.onset))) {
      if (model_holds && onc_law) {
        s.zero_torque = driveline_observer_step(s.zero_torque, oi, true, dt, p.driveline, p.observer);
        if (in.t_s - s.current.start_s >= p.tare_window_s) onset_glr_add(s.onset, in.t_s, s.zero_torque, p.onset);
      } else if (s.detector.t23_s >= 0) {
        onset_glr_refine_now(s.onset, p.onset);  // the samples end: refine on what there is
      }
    }
  }
  // The converter maps are steep near coupling, so the turbine torque from two noisy,
  // differently sampled speeds wanders by a few N m; while idle it is low-passed, and from
  // the start of a shift it is frozen (the pedal is held through a shift on this bench):
  // the offset of a frozen value is removed with the tare, a wandering one would not be.
  {
    const double tt = turbine_torque_nm(p.driveline, in.engine_radps, in.turbine_radps);
    if (s.turbine_torque_est_nm == 0) s.turbine_torque_est_nm = tt;
    if (!shifting(s.phase)) s.turbine_torque_est_nm += dt / p.turbine_torque_tau_s * (tt - s.turbine_torque_est_nm);
    if (!shifting(s.phase)) s.turbine_torque_live_nm = s.turbine_torque_est_nm;
    else s.turbine_torque_live_nm += std::min(1.0, dt / std::max(dt, p.loops.live_turbine_torque_tau_s)) * (tt - s.turbine_torque_live_nm);
    if (s.engine_lp_radps == 0) s.engine_lp_radps = in.engine_radps;
    s.engine_lp_radps += std::min(1.0, dt / std::max(dt, p.loops.engine_speed_tau_s)) * (in.engine_radps - s.engine_lp_radps);
  }
  const double onc_slip_radps = in.turbine_radps - p.driveline.ratio_2 * in.output_radps;
  if (s.phase >= Phase::kInertia && s.phase != Phase::kAborted && !s.t34_crossing_pending) {
    // The inertia-phase formula needs no turbine torque, and the observer has no bias of
    // its own: it is put on the torque-phase scale (whose tare is the hinge offset).
    // The off-going clutch vents slowly: until it has, its torque adds to T_os, r1 per
    // N m. Locked, it carries what it still carried at the hand-over (T_t - T_onc), taken
    // as decaying with its calibrated venting time; seen slipping (s.ofg_slipping, latched
    // by the ratio loop below) and t34 settled, it pulls back with its capacity on the slow
    // drain (ClosedLoopParams::ofg_drain_*). With the locked clutch's sign kept after the breakaway the estimate was 41 N m low (median)
    // over the first 120 ms of the phase (nominal, 25 %), the drag read as torque the
    // on-coming clutch did not carry; 13 N m low with it (what is left is not separated).
    // After t34 only what is published and the shift's own energy reading use it (four
    // campaign runs bit for bit the same with and without this, those aside).
    const double t_in = in.t_s - s.t_inertia_start_s;
    const double ofg_nm = s.ofg_slipping && t34_settled(s, p)
                              ? -ofg_drain_capacity_nm(p.loops, t_in, oil_viscosity_ratio(p.model, s.shaper.oil_temp_c))
                              : s.ofg_at_handover_nm * std::exp(-t_in / p.ofg_vent_tau_s);
    s.onc_torque_raw_nm =
        onc_torque_inertia_phase_nm(p.driveline, s.a_o, in.observer_torque_nm - p.driveline.ratio_1 * ofg_nm) + s.tare_nm;
  } else {
    // The inertia terms too are frozen: with 1st engaged the driveline accelerates with the
    // car (slowly changing), while the derivative of edge-timed speeds is noise of tens of
    // rad/s^2, which r1 J_t / (r1 - r2) would turn into several N m.
    if (s.driveline.initialised) {
      s.onc_torque_raw_nm = s.driveline.clutch_torque_nm();
    } else {
      s.onc_torque_raw_nm = onc_torque_torque_phase_nm(p.driveline, s.turbine_torque_ref_nm, s.a_t_ref, s.a_o_ref,
                                                       in.observer_torque_nm);
      // The frozen turbine torque misses the converter's answer to the clutch's drag (the
      // turbine slows against the engine, so T_t rises by kappa T_onc): T_os falls by
      // (r1 - r2 - r1 kappa) per N m of clutch torque, not by (r1 - r2).
      const DrivelineCalibration& dc = p.driveline;
      s.onc_torque_raw_nm *= (dc.ratio_1 - dc.ratio_2) / (dc.ratio_1 - dc.ratio_2 - dc.ratio_1 * dc.converter_feedback);
    }
    // Tare before t23: the plain mean since the fill started (the clutch has no capacity
    // yet); from t23 on, the offset of the detector's hinge, fitted on the same samples.
    if ((s.phase == Phase::kBoost || s.phase == Phase::kStroke) && s.detector.t23_s < 0) {
      ++s.tare_n;
      s.tare_nm += (s.onc_torque_raw_nm - s.tare_nm) / s.tare_n;
    }
    if (s.detector.t23_s >= 0) s.tare_nm = s.detector.offset_nm;
  }
  // t23 from the onset test: the tare is the estimate's mean before the onset.
  if (s.onset.detected && s.detector.t23_s < 0 && shifting(s.phase)) {
    s.detector.t23_s = s.onset.onset_s - p.onset.lag_s;
    double sum = 0;
    int n = 0;
    for (size_t i = 0; i < s.detector.t_s.size() && s.detector.t_s[i] < s.onset.onset_s; ++i, ++n) sum += s.detector.torque_nm[i];
    s.detector.offset_nm = n > 0 ? sum / n : 0.0;
    s.tare_nm = s.detector.offset_nm;
  }
  s.onc_torque_est_nm = s.onc_torque_raw_nm - s.tare_nm;

  abort_on_bad_input(s, in, faults, p);

  const DrivelineCalibration& d = p.driveline;
  const double v_mps = in.output_radps / p.driveline.final_drive * p.wheel_radius_m;
  switch (s.phase) {
    case Phase::kIdle: {
      s.onc_cmd_pa = 0;
      s.ofg_cmd_pa = p.line_pa;
      const bool ready = in.speeds_fresh && in.observer_fresh && in.engine_fresh && in.observer_valid && in.gear_engaged == 1;
      if (s.armed && ready && v_mps > p.shift_speed_base_mps + p.shift_speed_per_pedal_mps * in.pedal) {
        s.phase = Phase::kBoost;
        s.phase_start_s = in.t_s;
        s.armed = false;
        s.shaper = shaper_start(in.t_s, in.oil_temp_c, p.model, p.shaper, p.dt_s);
        detector_reset(s.detector);
        s.torque_pi = Pi{};
        s.ratio_pi = Pi{};
        s.est = initial_estimator_state(p.model, in.t_s);
        s.current = ShiftSummary{};
        s.inertia.clear();
        s.current.index = s.shift_index++;
        s.current.oil_temp_c = in.oil_temp_c;
        s.current.start_s = in.t_s;
        s.pre_shift_torque_nm = in.observer_torque_nm;

        s.tare_n = 0;
        s.tare_nm = 0;
        s.turbine_torque_ref_nm = s.turbine_torque_est_nm;
        s.a_t_ref = s.a_t_slow;
        s.a_o_ref = s.a_o_slow;
        s.t_inertia_start_s = -1;
        s.ofg_at_handover_nm = 0;
        s.zero_torque = s.driveline;
        s.breakaway_decides_t34 = false;
        s.region3_drive_started = false;
        s.t34_crossing_pending = false;
        s.onset = s.zero_torque.initialised ? onset_glr_start(s.zero_torque, p.driveline, dt, p.onset) : OnsetGlrState{};
      }
      break;
    }
    case Phase::kBoost:
    case Phase::kStroke: {
      if (in.t_s - s.current.start_s >= p.tare_window_s)
        detector_add(s.detector, in.t_s, s.onc_torque_raw_nm, region3_ceiling_nm(p, onc_slip_radps), detector_params(s, p));
      s.onc_cmd_pa = shaper_command(s.shaper, s.est, p.model, s.detector.t23_s >= 0, in.t_s, dt, s.theta1, p.shaper);
      s.ofg_cmd_pa = p.line_pa;
      s.phase = s.shaper.stage == ShaperStage::kBoost ? Phase::kBoost : Phase::kStroke;
      s.stroke_floor_pa = s.onc_cmd_pa;
      if (s.shaper.stage == ShaperStage::kDone) {
        s.phase = Phase::kTorque;
        s.phase_start_s = in.t_s;
        s.t_torque_start_s = in.t_s;
        s.current.torque_phase_to_plates =
            p.loops.torque_phase_to_plates_nm > 0 &&
            s.turbine_torque_ref_nm > region3_ceiling_nm(p, onc_slip_radps) + p.loops.torque_phase_to_plates_nm;
      }
      break;
    }
    case Phase::kTorque: {
      detector_add(s.detector, in.t_s, s.onc_torque_raw_nm, region3_ceiling_nm(p, onc_slip_radps), detector_params(s, p));
      const double tt = std::max(0.0, s.turbine_torque_ref_nm);
      const double frac = std::min(1.0, (in.t_s - s.t_torque_start_s) / p.loops.torque_phase_s);  // as its law's
      s.onc_cmd_pa = torque_phase_onc_pa(s, p, tt, in.t_s, onc_slip_radps, dt);
      const double still = std::max(p.loops.ofg_floor_nm, (tt - std::max(0.0, s.onc_torque_est_nm)) * p.loops.ofg_margin);
      s.ofg_cmd_pa = std::min(p.line_pa, p.ofg_map.pressure_for(still, 0.0));
      // Not before the on-coming clutch is seen to carry torque: where the model's t23 came
      // early (the torque phase began on it), releasing the off-going clutch on time alone
      // would leave the engine with neither (flare); max_shift_s bounds the wait. A phase run
      // on to the plates (ClosedLoopParams::torque_phase_to_plates_nm) ends past the ceiling
      // instead of on its clock, and that crossing is its t34, read now.
      const bool to_plates = s.current.torque_phase_to_plates;
      const double ceiling_nm = region3_ceiling_nm(p, onc_slip_radps);
      const bool past_ceiling = to_plates && s.onc_torque_est_nm >= (1.0 + p.breakaway.ceiling_margin) * ceiling_nm;
      // Or, adaptive and the model's t34 trusted here, a VFS delay before it
      // (ClosedLoopParams::to_plates_on_model_t34): the crossing is then read after the phase.
      bool model_at_plates = false;
      if (to_plates && p.loops.to_plates_on_model_t34 && p.shaper.adaptive &&
          region3_drive_trusted(s.theta1, s.shaper.oil_temp_c, p.loops)) {
        const double lead_s = p.loops.to_plates_model_lead_s;
        const double t34_s = model_t34_forecast_s(s.est, s.onc_cmd_pa, s.shaper.oil_temp_c, p.dt_s, lead_s + p.dt_s, p.model);
        model_at_plates = s.est.region == 4 || (t34_s >= 0 && t34_s - s.est.t_s <= lead_s);
      }
      if (s.detector.t23_s >= 0 && ((frac >= 1.0 && !to_plates) || past_ceiling || model_at_plates || s.onc_torque_est_nm >= 0.95 * tt)) {
        if (to_plates && s.detector.t34_s < 0) {
          if (past_ceiling || !model_at_plates) {
            s.detector.t34_s = to_plates_t34_s(s.detector, detector_params(s, p), ceiling_nm, in.t_s);
          } else {
            s.t34_crossing_pending = true;
            s.current.handed_over_on_model = true;
            s.pending_peak_nm = s.onc_torque_est_nm;
          }
        }
        s.phase = Phase::kInertia;
        s.phase_start_s = in.t_s;
        s.t_inertia_start_s = in.t_s;
        s.t_speed_change_s = -1;
        s.t_plan_s = -1;
        s.ratio_ref = d.ratio_1;  // the plan's bumpless start reads the last tick's reference
        s.ofg_slipping = false;
        s.w_o_at_inertia = in.output_radps;
        // The turbine torque now: the converter has answered the drag, so the frozen value
        // is several N m low. The off-going clutch still carries it less the on-coming's.
        const double tt_now = s.driveline.initialised ? driveline_turbine_torque_nm(s.driveline, p.driveline)
                                                       : tt + d.converter_feedback * std::max(0.0, s.onc_torque_est_nm);
        s.ofg_at_handover_nm = std::max(0.0, tt_now - std::max(0.0, s.onc_torque_est_nm));
        // The road load for F0's momentum sum: the observer's, now (it stops with 1st gear).
        s.inertia.road_load_known = s.driveline.initialised;
        if (s.driveline.initialised) s.inertia.road_load_nm = s.driveline.x(DrivelineObserverState::kRoad);
        // Above what the on-coming clutch can carry before the plates, the off-going one
        // must hold until t34: its breakaway then marks t34.
        s.breakaway = BreakawayState{};
        s.breakaway_decides_t34 = p.t34_from_breakaway && !to_plates &&
                                  tt_now >= (1.0 + p.breakaway.ceiling_margin) * ceiling_nm;
      }
      break;
    }
    case Phase::kInertia: {
      if (s.t34_crossing_pending) {
        // Ended on the model's t34 (ClosedLoopParams::to_plates_on_model_t34): the crossing is
        // read as the torque phase would have, on the driveline observer's estimate while
        // 1st gear still holds; once it lets go, from the samples so far.
        const double ceiling_nm = region3_ceiling_nm(p, onc_slip_radps);
        const bool held = s.driveline.initialised;
        DetectorParams samples_only = detector_params(s, p);
        samples_only.t34_from_ceiling = false;  // its own rule below, with the torque phase's lag
        if (held) detector_add(s.detector, in.t_s, s.onc_torque_raw_nm, ceiling_nm, samples_only);
        // The estimate falls once the push breaks the off-going clutch loose (the observer's
        // 1st-gear model no longer holds, a tick or two before the gear says so): then the
        // crossing is read on the samples up to the estimate's highest. Traced (40 % pedal):
        // one shift's estimate peaked at 41.8 N m, under the threshold, and fell to -56 before
        // 1st gear was let go; the line through the fall read t34 20 ms late.
        if (held) s.pending_peak_nm = std::max(s.pending_peak_nm, s.onc_torque_est_nm);
        const bool falling = s.onc_torque_est_nm < s.pending_peak_nm - p.loops.to_plates_read_fall_nm;
        if (s.detector.t34_s >= 0) {
          s.t34_crossing_pending = false;
        } else if (!held || falling) {
          DetectorState d = s.detector;
          size_t peak = d.torque_nm.size();
          for (size_t i = d.torque_nm.size(); i-- > 0 && d.t_s[i] >= s.t_inertia_start_s;)
            if (peak == d.torque_nm.size() || d.torque_nm[i] > d.torque_nm[peak]) peak = i;
          if (peak < d.torque_nm.size()) {
            d.t_s.resize(peak + 1);
            d.torque_nm.resize(peak + 1);
          }
          s.detector.t34_s = to_plates_t34_s(d, detector_params(s, p), ceiling_nm, d.t_s.empty() ? in.t_s : d.t_s.back());
          s.t34_crossing_pending = false;
        } else if (s.onc_torque_est_nm >= (1.0 + p.breakaway.ceiling_margin) * ceiling_nm) {
          s.detector.t34_s = to_plates_t34_s(s.detector, detector_params(s, p), ceiling_nm, in.t_s);
          s.t34_crossing_pending = false;
        }
      } else if (in.t_s - s.t_inertia_start_s >= p.ofg_release_s) {
        // Not the first samples after the hand-over: the off-going clutch's venting is least known.
        detector_add(s.detector, in.t_s, s.onc_torque_raw_nm, region3_ceiling_nm(p, onc_slip_radps), detector_params(s, p));
      }
      const bool watch_breakaway = breakaway_watched(s, p);
      const bool watching = watch_breakaway && (s.breakaway.t34_s < 0 || s.breakaway.provisional);
      if ((s.breakaway_decides_t34 && s.detector.t34_s < 0) || watching) {
        const double ofg_slip_radps = in.turbine_radps - d.ratio_1 * in.output_radps;
        if (s.breakaway_decides_t34) breakaway_add(s.breakaway, in.t_s, ofg_slip_radps, p.breakaway);
        else breakaway_watch_add(s.breakaway, in.t_s, ofg_slip_radps, p.breakaway);
        if (s.breakaway.t34_s >= 0 && (s.breakaway_decides_t34 || s.breakaway.slope_radps2 >= p.breakaway.steep_radps2))
          s.detector.t34_s = std::max(s.detector.t23_s, s.breakaway.t34_s);
      }
      const double tt = std::max(0.0, s.turbine_torque_ref_nm);
      if (torque_law_holds(s, p, in.t_s)) {
        // The speed-ratio loop takes over after this, its integral still at the shift's 0.
        s.onc_cmd_pa = torque_phase_onc_pa(s, p, tt, in.t_s, onc_slip_radps, dt);
      } else {
        const double frac = std::min(1.0, (in.t_s - s.phase_start_s) / p.loops.inertia_phase_s);
        double sr_target = d.ratio_1 + (d.ratio_2 - d.ratio_1) * frac;
        const double change_s = p.loops.speed_change_s > 0 ? p.loops.speed_change_s : p.loops.inertia_phase_s;
        // Not on a shift run on to the plates: its push is the live turbine torque's and the
        // off-going clutch's overpowering (ClosedLoopParams::torque_phase_to_plates_nm).
        // And only where the turbine torque is not well below Region 3's ceiling
        // (ClosedLoopParams::speed_change_plan_margin_nm), decided at the re-aim: there (15 %
        // pedal) the on-coming clutch takes the torque in Region 3, the off-going one creeps
        // loose before the plates and the turbine lurches there; a plan started mid-lurch
        // carried the converter's torque on top of what the integral already held (the
        // calibrated shifts' peak 157 -> 198 N m on x_max -10 %, full campaign at 15 %,
        // /tmp/s28/P15c-1), and the longer plan made them 15-25 ms longer.
        if (s.t_speed_change_s < 0)
          s.converter_shift = p.loops.speed_change_ff == SpeedChangeFf::kConverter && p.loops.speed_change_reaim &&
                              !s.current.torque_phase_to_plates &&
                              !below_region3_ceiling(s, p, onc_slip_radps, p.loops.speed_change_plan_margin_nm);
        const bool converter_ff = s.converter_shift;
        // The change's plan once it is under way (ClosedLoopParams::speed_change_ff).
        const double plan_s = converter_ff && p.loops.speed_change_plan_s > 0 ? p.loops.speed_change_plan_s : change_s;
        const double sr = in.turbine_radps / std::max(1.0, in.output_radps);
        if (p.loops.speed_change_reaim) {
          // From where the reference stands, not from the measured ratio: a reference that
          // jumped back would drop the PI's proportional push just after the breakaway,
          // where the shaft's torque is recovering from its dip (and, at low pedal, where the
          // slip creeps before the plates, the push that takes the piston there).
          const double ofg_slip_radps = d.ratio_1 * in.output_radps - in.turbine_radps;
          if (s.t_speed_change_s < 0 && ofg_slip_radps >= p.loops.speed_change_slip_radps) {
            const double rate = (d.ratio_1 - d.ratio_2) * in.output_radps / plan_s;  // rad/s^2
            s.t_speed_change_s = std::max(s.phase_start_s, in.t_s - ofg_slip_radps / std::max(1.0, rate));
            s.t_ratio_reaim_s = in.t_s;
            s.ratio_ref_at_reaim = sr_target;
          }
          // kConverter: the plan, from the measured ratio, once the change is under way and
          // the model is at the plates. Why not at the re-aim itself (measured before the
          // ceiling's rule above kept such shifts on the frozen torque): at 15 % pedal on K_is
          // +10 % the slip creeps past speed_change_slip before the plates, and the plan's
          // push from there steepened the creep into what the watch took for the plates'
          // breakaway (t34 p90 8.3 ms against 2.4, three seeds of 10 calibrated shifts); with
          // the plan's reference but no push until t34 was settled, the piston was left short
          // of the plates (64.6 ms). Bumpless: the proportional push the jump back to the
          // measured ratio would drop goes into the integral, which then leaks
          // (ratio_integral_leak_s); without it that step cost the same test 4.4 ms.
          if (converter_ff && s.t_speed_change_s >= 0 && s.t_plan_s < 0 && s.est.region == 4) {
            s.t_plan_s = in.t_s;
            if (p.loops.ki_ratio_pas > 0) s.ratio_pi.integral += p.loops.kp_ratio_pa * (sr - s.ratio_ref) / p.loops.ki_ratio_pas;
            s.ratio_at_plan = sr;
            s.engine_plan_radps = s.engine_lp_radps;
            s.w_o_at_plan = in.output_radps;
          }
          if (s.t_speed_change_s >= 0) {
            const double from_s = s.t_plan_s >= 0 ? s.t_plan_s : s.t_ratio_reaim_s;
            const double from_ratio = s.t_plan_s >= 0 ? s.ratio_at_plan : s.ratio_ref_at_reaim;
            // The plan's time from the re-aim's tick, not from the backdated start: after a
            // steep breakaway that backdate follows the step at the plates (16-42 ms;
            // ClosedLoopParams::speed_change_plan_from_reaim).
            const double anchor_s =
                converter_ff && p.loops.speed_change_plan_from_reaim ? s.t_ratio_reaim_s : s.t_speed_change_s;
            const double left_s = anchor_s + plan_s - from_s;
            const double f = left_s > 0 ? std::min(1.0, (in.t_s - from_s) / left_s) : 1.0;
            sr_target = from_ratio + (d.ratio_2 - from_ratio) * f;
          }
        }
        // The deceleration asked for: before the change, that of one speed_change_s long
        // (the push at the plates); once under way, the plan's.
        const double decel = (d.ratio_1 - d.ratio_2) * in.output_radps / (s.t_speed_change_s >= 0 ? plan_s : change_s);  // rad/s^2
        double tt_ff = tt;
        s.ofg_slipping = s.ofg_slipping || d.ratio_1 * in.output_radps - in.turbine_radps >= p.loops.speed_change_slip_radps;
        // The drag's push (ClosedLoopParams::ofg_drag_ff) once the off-going clutch drags,
        // not holds: before its breakaway it carries what the on-coming one does not (and at
        // low pedal the on-coming clutch takes it all in Region 3: a push then would break it
        // loose before the plates). And only once t34 is settled, a precaution: a push while
        // the watch still looks may steepen a creeping slip into what it takes for the
        // plates' breakaway. (The 10 shifts that prompted it, 15 % pedal, K_is +10 %,
        // calibrated, read one 9-10 ms early with the push from the slip's 5 rad/s on, and
        // do with this gate too, the read coming before the push: a noise sample's luck.
        // Over 240 shifts, 24 seeds, 9 reads off by more than 4 ms against 16 without it.)
        if (s.current.torque_phase_to_plates) {
          // The turbine torque as it is now, and the off-going clutch's capacity still to be
          // overcome: its command at the hand-over, venting, plus a margin venting alike
          // (ClosedLoopParams::ofg_overpower_margin_nm) or times a factor (ofg_overpower).
          const double at_handover_nm = s.ofg_at_handover_nm * p.loops.ofg_margin;
          const double ofg_capacity_nm = at_handover_nm * std::exp(-(in.t_s - s.t_inertia_start_s) / p.ofg_vent_tau_s);
          const double overpower = p.loops.ofg_overpower_margin_nm > 0
                                       ? 1.0 + p.loops.ofg_overpower_margin_nm / std::max(1.0, at_handover_nm)
                                       : p.loops.ofg_overpower;
          tt_ff = std::max(tt, s.turbine_torque_live_nm) + overpower * ofg_capacity_nm;
        } else {
          if (p.loops.ofg_drag_ff > 0 && s.ofg_slipping && s.est.region == 4 && t34_settled(s, p))
            tt_ff += p.loops.ofg_drag_ff * ofg_drain_capacity_nm(p.loops, in.t_s - s.t_inertia_start_s,
                                                                 oil_viscosity_ratio(p.model, s.shaper.oil_temp_c));
          if (s.t_plan_s >= 0) {
            // The turbine on the plan, the reference (the output speed as at the plan's start:
            // the measured one carries the shaft's oscillation into the converter's steep map),
            // the engine predicted against it; only the rise over the frozen value is added.
            const double wt_plan = sr_target * s.w_o_at_plan;
            s.engine_plan_radps = engine_speed_step_radps(d, s.engine_plan_radps, wt_plan, in.engine_torque_nm, dt);
            tt_ff += std::max(0.0, turbine_torque_nm(d, s.engine_plan_radps, wt_plan) - tt);
          }
        }
        s.ratio_ref = sr_target;
        const double ff = p.onc_map.pressure_for(tt_ff + d.turbine_inertia_kgm2 * decel, onc_slip_radps);
        if (s.t_plan_s >= 0 && p.loops.ratio_integral_leak_s > 0)
          s.ratio_pi.integral *= std::exp(-dt / p.loops.ratio_integral_leak_s);
        const double fb = s.ratio_pi.step(sr - sr_target, dt, p.loops.kp_ratio_pa, p.loops.ki_ratio_pas, -400e3, 400e3);
        s.onc_cmd_pa = std::clamp(std::max(ff + fb, region3_drive_floor_pa(s, p, onc_slip_radps)), 0.0, p.line_pa);
      }
      s.ofg_cmd_pa = 0;
      // Samples for F0 once the clutch is at the plates and the off-going one has vented.
      if (s.detector.t34_s >= 0 && s.est.region == 4 && in.speeds_fresh &&
          in.t_s >= std::max(s.t_inertia_start_s, s.detector.t34_s) + p.f0_ident.settle_s) {
        InertiaPhaseSamples& w = s.inertia;
        w.t_s.push_back(in.t_s);
        w.output_radps.push_back(in.output_radps);
        w.wheel_radps.push_back(in.wheel_radps);
        w.pressure_pa.push_back(s.est.p_pa);
        w.mu_ratio.push_back(p.onc_map.mu_at(onc_slip_radps) / p.onc_map.mu);
      }
      if (std::abs(in.turbine_radps - d.ratio_2 * in.output_radps) < p.loops.lock_slip_radps) {
        s.phase = Phase::kLockUp;
        s.phase_start_s = in.t_s;
        s.lockup_cmd_pa = s.onc_cmd_pa;
      }
      break;
    }
    case Phase::kLockUp:
      s.lockup_cmd_pa = std::min(p.loops.lock_pa, s.lockup_cmd_pa + p.loops.lock_ramp_paps * dt);
      s.onc_cmd_pa = s.lockup_cmd_pa;
      s.ofg_cmd_pa = 0;
      if (in.gear_engaged == 2 || in.t_s - s.phase_start_s > 0.3) finish(s, in, false, "", p);
      break;
    case Phase::kSettle:
      s.onc_cmd_pa = p.loops.lock_pa;
      s.ofg_cmd_pa = 0;
      break;
    case Phase::kAborted:
      // Safe state: 1st gear held, the on-coming clutch released.
      s.onc_cmd_pa = 0;
      s.ofg_cmd_pa = p.line_pa;
      break;
  }

  if (shifting(s.phase)) {
    ShiftSummary& m = s.current;
    m.onc_cmd_pa.push_back(s.onc_cmd_pa);
    m.torque_dip_nm = std::max(m.torque_dip_nm, s.pre_shift_torque_nm - in.observer_torque_nm);
    m.torque_peak_nm = std::max(m.torque_peak_nm, in.observer_torque_nm - s.pre_shift_torque_nm);
    m.turbine_flare_radps = std::max(m.turbine_flare_radps, in.turbine_radps - d.ratio_1 * in.output_radps);
    const double slip = in.turbine_radps - d.ratio_2 * in.output_radps;
    m.clutch_energy_j += std::max(0.0, s.onc_torque_est_nm) * std::max(0.0, slip) * dt;
  }
  return outputs_of(s);
}

ShiftEvidence shift_evidence(const ShiftSummary& m, double dt_s) {
  ShiftEvidence ev;
  ev.e = Eigen::Vector2d(m.t23_hat_s - m.t23_s, m.t34_hat_s - m.t34_s);
  ev.cmd_pa = m.onc_cmd_pa;
  ev.dt_s = dt_s;
  ev.oil_temp_c = m.oil_temp_c;
  ev.f0 = m.f0_fit;
  return ev;
}

}  // namespace clutch_hil::controller
