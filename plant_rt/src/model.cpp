#include "clutch_hil/plant/model.hpp"

#include <algorithm>
#include <cmath>

namespace clutch_hil::plant {
namespace {

constexpr double kSoftplusVolume_m3 = 1e-9;  // knee of the fill law (a few kPa wide)
constexpr double kGravity = 9.81;

double softplus(double d, double eps) {
  const double z = d / eps;
  if (z > 30) return d;
  if (z < -30) return eps * std::exp(z);
  return eps * std::log1p(std::exp(z));
}

// sqrt(dP) regularised near zero so the flow law has a finite slope there.
double sqrt_reg(double dp, double pt) { return dp / std::sqrt(dp + pt); }

double interp(const std::vector<double>& xs, const std::vector<double>& ys, double x) {
  if (x <= xs.front()) return ys.front();
  if (x >= xs.back()) return ys.back();
  const auto it = std::upper_bound(xs.begin(), xs.end(), x);
  const size_t i = static_cast<size_t>(it - xs.begin());
  const double t = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
  return ys[i - 1] + t * (ys[i] - ys[i - 1]);
}

double friction_coeff(const ClutchParams& c, double slip) {
  return c.mu_slip + c.mu_slope * std::tanh(std::abs(slip) / c.mu_slip_ref_radps);
}

struct Hydraulic {
  double pressure, flow, leak, drain, clamp, region_x;
  int region;
};

// One clutch's hydraulics from its four states.
Hydraulic hydraulics(const ClutchParams& c, const OilParams& oil, double p_s, double vol, double x, PistonMode pm) {
  Hydraulic h{};
  const double vc = chamber_capacity_m3(c, x);
  h.pressure = c.bulk_modulus_pa / vc * softplus(vol - vc, kSoftplusVolume_m3);
  const double visc_ratio = oil.viscosity_ref_pas / viscosity_pas(oil);  // > 1 when hot
  const double turb_ratio = std::min(1.0, std::pow(visc_ratio, 0.25));
  const double dp = p_s - h.pressure;
  if (dp >= 0)
    h.flow = c.k1_fill * visc_ratio * dp + c.k2_fill * turb_ratio * sqrt_reg(dp, c.sqrt_transition_pa);
  else
    h.flow = -(c.k1_drain * visc_ratio * -dp + c.k2_drain * turb_ratio * sqrt_reg(-dp, c.sqrt_transition_pa));
  h.leak = c.leak_m3pspa * h.pressure;
  // The feed line drains through the exhaust only while the clutch is released (P ~ 0).
  const double drainable = vol - (vc - c.drainable_m3);
  h.drain = drainable > 0 ? drainable / c.drain_time_s * std::exp(-h.pressure / 5e3) : 0.0;
  if (pm == PistonMode::kPlates) {
    h.clamp = std::max(0.0, h.pressure * c.area_m2 - c.f0_n);
    h.region = 4;
  } else if (pm == PistonMode::kMoving && x < c.x_free_m) {
    h.clamp = c.k_iso_npm * (c.x_free_m - x);
    h.region = 3;
  } else {
    h.clamp = 0;
    h.region = pm == PistonMode::kRest ? 1 : 2;
  }
  return h;
}

double spring_force(const ClutchParams& c, double x) {
  return c.f0_n - c.k_return_npm * x + c.k_iso_npm * std::max(0.0, c.x_free_m - x);
}

// Driveline torques and accelerations for the current modes.
struct Drive {
  double t_e, t_p, t_t, t_s, t_road;
  double t_onc, t_ofg;          // clutch torques (turbine side)
  double cap_onc, cap_ofg;      // slip capacities (mu at the current slip)
  double s_onc, s_ofg;          // slip speeds, rad/s
  double dw_e, dw_t, dw_o, dw_w;
};

Drive drive(const State& x, const Inputs& u, const PlantParams& p, const Modes& m, double clamp_onc, double clamp_ofg) {
  const DrivelineParams& d = p.driveline;
  Drive r{};
  const double w_e = x[ix::kEngine], w_t = x[ix::kTurbine], w_o = x[ix::kOutput], w_w = x[ix::kWheel];
  r.t_e = engine_torque_nm(u.pedal, w_e, d);
  r.t_p = pump_torque_nm(w_e, w_t, d);
  const double sr = w_t / std::max(w_e, 1.0);
  const double tr = sr < d.tc_coupling_sr ? d.tc_stall_torque_ratio - (d.tc_stall_torque_ratio - 1.0) * sr / d.tc_coupling_sr : 1.0;
  r.t_t = tr * r.t_p;
  const double rel = w_o - d.final_drive * w_w;
  r.t_s = d.shaft_stiffness_nmprad * x[ix::kTwist] + d.shaft_damping_nmsprad * rel;
  const double v = d.wheel_radius_m * w_w;
  const double roll = d.vehicle_mass_kg * kGravity * d.rolling_coeff * std::tanh(v / 0.1);
  const double slope = d.vehicle_mass_kg * kGravity * d.grade;
  const double aero = 0.5 * d.air_density_kgpm3 * d.drag_area_m2 * v * std::abs(v);
  r.t_road = d.wheel_radius_m * (roll + slope + aero);
  r.s_onc = w_t - d.ratio_2 * w_o;
  r.s_ofg = w_t - d.ratio_1 * w_o;
  r.cap_onc = friction_coeff(p.onc, r.s_onc) * p.onc.radius_m * p.onc.faces * clamp_onc;
  r.cap_ofg = friction_coeff(p.ofg, r.s_ofg) * p.ofg.radius_m * p.ofg.faces * clamp_ofg;
  const double j_t = d.turbine_inertia_kgm2, j_o = d.output_inertia_kgm2;
  const double j_v = d.vehicle_mass_kg * d.wheel_radius_m * d.wheel_radius_m;
  r.dw_e = (r.t_e - r.t_p) / d.engine_inertia_kgm2;
  r.dw_w = (d.final_drive * r.t_s - r.t_road) / j_v;

  if (m.ofg == FrictionMode::kLocked || m.onc == FrictionMode::kLocked) {
    const bool ofg_locked = m.ofg == FrictionMode::kLocked;
    const double r_i = ofg_locked ? d.ratio_1 : d.ratio_2;
    const double r_j = ofg_locked ? d.ratio_2 : d.ratio_1;
    const double t_j = ofg_locked ? m.onc_dir * r.cap_onc : m.ofg_dir * r.cap_ofg;
    r.dw_o = (r_i * (r.t_t - t_j) + r_j * t_j - r.t_s) / (j_o + j_t * r_i * r_i);
    r.dw_t = r_i * r.dw_o;
    const double t_i = r.t_t - t_j - j_t * r.dw_t;
    r.t_ofg = ofg_locked ? t_i : t_j;
    r.t_onc = ofg_locked ? t_j : t_i;
  } else {
    r.t_onc = m.onc_dir * r.cap_onc;
    r.t_ofg = m.ofg_dir * r.cap_ofg;
    r.dw_t = (r.t_t - r.t_onc - r.t_ofg) / j_t;
    r.dw_o = (d.ratio_1 * r.t_ofg + d.ratio_2 * r.t_onc - r.t_s) / j_o;
  }
  return r;
}

struct Eval {
  Hydraulic onc, ofg;
  Drive dr;
};

Eval evaluate(const State& x, const Inputs& u, const PlantParams& p, const Modes& m) {
  Eval e;
  e.onc = hydraulics(p.onc, p.oil, x[ix::kOncSupply], x[ix::kOncVolume], x[ix::kOncX], m.onc_piston);
  e.ofg = hydraulics(p.ofg, p.oil, x[ix::kOfgSupply], x[ix::kOfgVolume], x[ix::kOfgX], m.ofg_piston);
  e.dr = drive(x, u, p, m, e.onc.clamp, e.ofg.clamp);
  return e;
}

void clutch_derivatives(const ClutchParams& c, const OilParams& oil, double cmd, const Hydraulic& h, PistonMode pm,
                        double x, double v, double& dps, double p_s, double& dvol, double& dx, double& dv) {
  const double target = std::clamp(cmd, 0.0, oil.line_pressure_pa);
  dps = (target - p_s) / c.vfs_tau_s;
  dvol = h.flow - h.leak - h.drain;
  if (pm == PistonMode::kMoving) {
    dx = v;
    dv = (-h.pressure * c.area_m2 + spring_force(c, x) - c.damping_nspm * v) / c.mass_kg;
  } else {
    dx = 0;
    dv = 0;
  }
}

// Piston roots: in a stop, the net force that would move it off; moving, the stops.
void piston_roots(const ClutchParams& c, PistonMode pm, double x, double pressure, double& g1, double& g2) {
  switch (pm) {
    case PistonMode::kRest:  // leaves when the pressure force exceeds the preload at rest
      g1 = pressure * c.area_m2 - (c.f0_n - c.k_return_npm * c.x_max_m);
      g2 = 1.0;
      break;
    case PistonMode::kPlates:  // leaves when the springs push back harder than the pressure
      g1 = pressure * c.area_m2 - (c.f0_n + c.k_iso_npm * c.x_free_m);
      g2 = 1.0;
      break;
    case PistonMode::kMoving:
      g1 = x;                 // reaches the plates
      g2 = c.x_max_m - x;     // reaches the rest stop
      break;
  }
}

}  // namespace

double chamber_capacity_m3(const ClutchParams& c, double x) { return c.dead_volume_m3 + c.area_m2 * (c.x_max_m - x); }

double volume_for_pressure_m3(const ClutchParams& c, double x, double pressure_pa) {
  const double vc = chamber_capacity_m3(c, x);
  const double excess = pressure_pa * vc / c.bulk_modulus_pa;  // softplus^-1 for excess >> knee
  const double z = excess / kSoftplusVolume_m3;
  const double inv = z > 30 ? excess : kSoftplusVolume_m3 * std::log(std::expm1(std::max(z, 1e-12)));
  return vc + inv;
}

double engine_torque_nm(double pedal, double w_e, const DrivelineParams& d) {
  const double full = interp(d.engine_map_speed_radps, d.engine_map_torque_nm, w_e);
  const double friction = d.engine_friction_nm * std::tanh(w_e / 5.0) + d.engine_friction_per_radps * w_e;
  // Idle governor: adds torque below idle speed (proportional, limited), as an ECU does.
  const double idle = std::clamp(4.0 * (d.engine_idle_radps - w_e), 0.0, 60.0);
  return std::clamp(pedal, 0.0, 1.0) * full - friction + idle;
}

double pump_torque_nm(double w_e, double w_t, const DrivelineParams& d) {
  const double sr = w_t / std::max(w_e, 1.0);
  const double c = d.tc_capacity_nms2 * (1.0 - std::pow(std::min(sr, 1.5), 8));
  return c * w_e * std::abs(w_e);
}

void derivatives(const State& x, const Inputs& u, const PlantParams& p, const Modes& m, State& f) {
  const Eval e = evaluate(x, u, p, m);
  clutch_derivatives(p.onc, p.oil, u.onc_cmd_delayed_pa, e.onc, m.onc_piston, x[ix::kOncX], x[ix::kOncV],
                     f[ix::kOncSupply], x[ix::kOncSupply], f[ix::kOncVolume], f[ix::kOncX], f[ix::kOncV]);
  clutch_derivatives(p.ofg, p.oil, u.ofg_cmd_delayed_pa, e.ofg, m.ofg_piston, x[ix::kOfgX], x[ix::kOfgV],
                     f[ix::kOfgSupply], x[ix::kOfgSupply], f[ix::kOfgVolume], f[ix::kOfgX], f[ix::kOfgV]);
  const Drive& r = e.dr;
  const DrivelineParams& d = p.driveline;
  f[ix::kEngine] = r.dw_e;
  f[ix::kTurbine] = r.dw_t;
  f[ix::kOutput] = r.dw_o;
  f[ix::kWheel] = r.dw_w;
  const double rel = x[ix::kOutput] - d.final_drive * x[ix::kWheel];
  f[ix::kTwist] = rel;
  f[ix::kWorkEngine] = r.t_e * x[ix::kEngine];
  f[ix::kWorkConverter] = r.t_p * x[ix::kEngine] - r.t_t * x[ix::kTurbine];
  f[ix::kWorkClutch] = (m.onc == FrictionMode::kSlip ? r.t_onc * r.s_onc : 0.0) +
                       (m.ofg == FrictionMode::kSlip ? r.t_ofg * r.s_ofg : 0.0);
  f[ix::kWorkDamper] = d.shaft_damping_nmsprad * rel * rel;
  f[ix::kWorkRoad] = r.t_road * x[ix::kWheel];
}

void root_functions(const State& x, const Inputs& u, const PlantParams& p, const Modes& m,
                    std::array<double, root::kCount>& g) {
  const Eval e = evaluate(x, u, p, m);
  piston_roots(p.onc, m.onc_piston, x[ix::kOncX], e.onc.pressure, g[root::kOncPiston], g[root::kOncPiston2]);
  piston_roots(p.ofg, m.ofg_piston, x[ix::kOfgX], e.ofg.pressure, g[root::kOfgPiston], g[root::kOfgPiston2]);
  g[root::kOncXfree] = m.onc_piston == PistonMode::kMoving ? x[ix::kOncX] - p.onc.x_free_m : 1.0;
  const double static_onc = p.onc.mu_static * p.onc.radius_m * p.onc.faces * e.onc.clamp;
  const double static_ofg = p.ofg.mu_static * p.ofg.radius_m * p.ofg.faces * e.ofg.clamp;
  // Slipping: slip reaching zero in its direction. Locked: margin of static capacity
  // over the torque the clutch must carry.
  g[root::kOncFriction] = m.onc == FrictionMode::kLocked ? static_onc - std::abs(e.dr.t_onc) : m.onc_dir * e.dr.s_onc;
  g[root::kOfgFriction] = m.ofg == FrictionMode::kLocked ? static_ofg - std::abs(e.dr.t_ofg) : m.ofg_dir * e.dr.s_ofg;
}

Outputs outputs(const State& x, const Inputs& u, const PlantParams& p, const Modes& m) {
  const Eval e = evaluate(x, u, p, m);
  Outputs o{};
  auto fill = [](const Hydraulic& h, double p_s, double cap, double torque, double slip) {
    return ClutchOutputs{h.pressure, p_s, h.flow, h.clamp, cap, torque, slip, h.region};
  };
  o.onc = fill(e.onc, x[ix::kOncSupply], e.dr.cap_onc, e.dr.t_onc, e.dr.s_onc);
  o.ofg = fill(e.ofg, x[ix::kOfgSupply], e.dr.cap_ofg, e.dr.t_ofg, e.dr.s_ofg);
  o.engine_torque_nm = e.dr.t_e;
  o.pump_torque_nm = e.dr.t_p;
  o.turbine_torque_nm = e.dr.t_t;
  o.shaft_torque_nm = e.dr.t_s;
  o.road_torque_nm = e.dr.t_road;
  const DrivelineParams& d = p.driveline;
  const double j_v = d.vehicle_mass_kg * d.wheel_radius_m * d.wheel_radius_m;
  o.kinetic_energy_j = 0.5 * (d.engine_inertia_kgm2 * x[ix::kEngine] * x[ix::kEngine] +
                              d.turbine_inertia_kgm2 * x[ix::kTurbine] * x[ix::kTurbine] +
                              d.output_inertia_kgm2 * x[ix::kOutput] * x[ix::kOutput] +
                              j_v * x[ix::kWheel] * x[ix::kWheel] +
                              d.shaft_stiffness_nmprad * x[ix::kTwist] * x[ix::kTwist]);
  return o;
}

namespace {

void piston_event(const ClutchParams& c, PistonMode& pm, double& x, double& v, const int* roots, int r1, int r2,
                  bool& changed, bool* reached_plates) {
  if (!roots[r1] && !roots[r2]) return;
  switch (pm) {
    case PistonMode::kRest:
    case PistonMode::kPlates:
      if (roots[r1]) {
        pm = PistonMode::kMoving;
        v = 0;
        changed = true;
      }
      break;
    case PistonMode::kMoving:
      if (roots[r1] && v <= 0) {
        pm = PistonMode::kPlates;
        x = 0;
        v = 0;
        changed = true;
        if (reached_plates) *reached_plates = true;
      } else if (roots[r2] && v >= 0) {
        pm = PistonMode::kRest;
        x = c.x_max_m;
        v = 0;
        changed = true;
      }
      break;
  }
}

// Slip of one clutch reached zero: it locks if its static capacity holds the torque the
// locked driveline needs from it (and the other clutch is not locked: both locked is a
// kinematic contradiction while the vehicle moves). Otherwise it slips on in the direction
// of that torque (Karnopp): a slipping clutch's torque always has the sign of its slip.
// Not simply "the slip reverses": a root can also be found where the slip only grazes zero
// (right after a break-away the slip starts from a rounding residue of either sign, so
// dir * slip may begin at -1e-13 and cross zero at once); a blind reversal there left the
// clutch transmitting torque against its slip, generating energy.
void slip_reached_zero(State& x, Modes& m, const Inputs& u, const PlantParams& p, bool onc, bool& locked_up) {
  const DrivelineParams& d = p.driveline;
  const bool other_locked = onc ? m.ofg == FrictionMode::kLocked : m.onc == FrictionMode::kLocked;
  int& dir = onc ? m.onc_dir : m.ofg_dir;
  if (other_locked) {
    // This clutch's slip is then fixed by the gear ratios: it only passes zero with the car.
    dir = -dir;
    return;
  }
  Modes trial = m;
  (onc ? trial.onc : trial.ofg) = FrictionMode::kLocked;
  State xs = x;
  xs[ix::kTurbine] = (onc ? d.ratio_2 : d.ratio_1) * xs[ix::kOutput];
  const Eval e = evaluate(xs, u, p, trial);
  const ClutchParams& c = onc ? p.onc : p.ofg;
  const double holding = c.mu_static * c.radius_m * c.faces * (onc ? e.onc.clamp : e.ofg.clamp);
  const double needed = onc ? e.dr.t_onc : e.dr.t_ofg;
  if (std::abs(needed) <= holding) {
    m = trial;
    x = xs;
    locked_up = onc;
    return;
  }
  dir = needed >= 0 ? 1 : -1;
}

// A locked clutch broke away: it slips in the direction of the torque it was carrying.
void break_away(const State& x, Modes& m, const Inputs& u, const PlantParams& p, bool onc) {
  const Eval e = evaluate(x, u, p, m);
  if (onc) {
    m.onc = FrictionMode::kSlip;
    m.onc_dir = e.dr.t_onc >= 0 ? 1 : -1;
  } else {
    m.ofg = FrictionMode::kSlip;
    m.ofg_dir = e.dr.t_ofg >= 0 ? 1 : -1;
  }
}

}  // namespace

EventResult apply_events(State& x, Modes& m, const Inputs& u, const PlantParams& p, const int* rf) {
  EventResult r;
  if (rf[root::kOncXfree] && m.onc_piston == PistonMode::kMoving && x[ix::kOncV] < 0) r.onc_reached_xfree = true;
  piston_event(p.onc, m.onc_piston, x[ix::kOncX], x[ix::kOncV], rf, root::kOncPiston, root::kOncPiston2, r.changed,
               &r.onc_reached_plates);
  piston_event(p.ofg, m.ofg_piston, x[ix::kOfgX], x[ix::kOfgV], rf, root::kOfgPiston, root::kOfgPiston2, r.changed,
               nullptr);
  const Modes before = m;
  if (rf[root::kOncFriction]) {
    if (before.onc == FrictionMode::kLocked) break_away(x, m, u, p, true);
    else slip_reached_zero(x, m, u, p, true, r.onc_locked_up);
  }
  if (rf[root::kOfgFriction]) {
    if (before.ofg == FrictionMode::kLocked) break_away(x, m, u, p, false);
    else {
      bool unused = false;
      slip_reached_zero(x, m, u, p, false, unused);
    }
  }
  release_overloaded_locks(x, m, u, p);
  // Re-initialisation happens after every root, even if nothing changed (a grazing root),
  // so that the integrator restarts cleanly past it.
  r.changed = true;
  return r;
}

bool release_overloaded_locks(const State& x, Modes& m, const Inputs& u, const PlantParams& p) {
  if (m.onc != FrictionMode::kLocked && m.ofg != FrictionMode::kLocked) return false;
  const Eval e = evaluate(x, u, p, m);
  const double st_onc = p.onc.mu_static * p.onc.radius_m * p.onc.faces * e.onc.clamp;
  const double st_ofg = p.ofg.mu_static * p.ofg.radius_m * p.ofg.faces * e.ofg.clamp;
  bool released = false;
  if (m.onc == FrictionMode::kLocked && std::abs(e.dr.t_onc) > st_onc) {
    break_away(x, m, u, p, true);
    released = true;
  }
  if (m.ofg == FrictionMode::kLocked && std::abs(e.dr.t_ofg) > st_ofg) {
    break_away(x, m, u, p, false);
    released = true;
  }
  return released;
}

void settle_modes(State& x, Modes& m, const Inputs& u, const PlantParams& p) {
  const DrivelineParams& d = p.driveline;
  if (m.onc == FrictionMode::kLocked && m.ofg == FrictionMode::kLocked) m.onc = FrictionMode::kSlip;
  if (m.onc == FrictionMode::kLocked) x[ix::kTurbine] = d.ratio_2 * x[ix::kOutput];
  if (m.ofg == FrictionMode::kLocked) x[ix::kTurbine] = d.ratio_1 * x[ix::kOutput];
  const double s_onc = x[ix::kTurbine] - d.ratio_2 * x[ix::kOutput];
  const double s_ofg = x[ix::kTurbine] - d.ratio_1 * x[ix::kOutput];
  if (m.onc == FrictionMode::kSlip) m.onc_dir = s_onc >= 0 ? 1 : -1;
  if (m.ofg == FrictionMode::kSlip) m.ofg_dir = s_ofg >= 0 ? 1 : -1;
  release_overloaded_locks(x, m, u, p);
}

State state_scales(const PlantParams& p) {
  State s{};
  s[ix::kOncSupply] = s[ix::kOfgSupply] = 1e5;
  s[ix::kOncVolume] = s[ix::kOfgVolume] = 1e-8;   // volumes must resolve the kPa-wide knee
  s[ix::kOncX] = s[ix::kOfgX] = 1e-4;
  s[ix::kOncV] = s[ix::kOfgV] = 1e-3;
  s[ix::kEngine] = s[ix::kTurbine] = s[ix::kOutput] = s[ix::kWheel] = 1.0;
  s[ix::kTwist] = 1e-3;
  for (size_t i = ix::kWorkEngine; i <= ix::kWorkRoad; ++i) s[i] = 1.0;
  (void)p;
  return s;
}

}  // namespace clutch_hil::plant
