#include "clutch_hil/controller/closed_loop.hpp"

#include <algorithm>
#include <cmath>

namespace clutch_hil::controller {

const char* to_string(TorquePiWait w) {
  return w == TorquePiWait::kNever ? "never" : w == TorquePiWait::kAlways ? "always" : "after_approach";
}

std::optional<TorquePiWait> torque_pi_wait_named(std::string_view name) {
  for (auto w : {TorquePiWait::kNever, TorquePiWait::kAfterApproach, TorquePiWait::kAlways})
    if (name == to_string(w)) return w;
  return std::nullopt;
}

const char* to_string(SpeedChangeFf f) { return f == SpeedChangeFf::kConverter ? "converter" : "frozen"; }

std::optional<SpeedChangeFf> speed_change_ff_named(std::string_view name) {
  for (auto f : {SpeedChangeFf::kFrozen, SpeedChangeFf::kConverter})
    if (name == to_string(f)) return f;
  return std::nullopt;
}

double ofg_drain_capacity_nm(const ClosedLoopParams& p, double t_since_release_s, double visc_ratio) {
  const double drain_s = p.ofg_drain_s * std::pow(visc_ratio, p.ofg_drain_visc_exponent);
  if (drain_s <= 0 || t_since_release_s < 0) return 0.0;
  return p.ofg_drain_nm * std::max(0.0, 1.0 - t_since_release_s / drain_s);
}

double ClutchTorqueMap::mu_at(double slip) const { return mu + mu_slope * std::tanh(std::abs(slip) / slip_ref_radps); }

double ClutchTorqueMap::pressure_for(double torque_nm, double slip) const {
  return (std::max(0.0, torque_nm) / (mu_at(slip) * radius_m * faces) + f0_n) / area_m2;
}

double Pi::step(double e, double dt, double kp, double ki, double lo, double hi) {
  const double out = kp * e + ki * (integral + e * dt);
  // Anti-windup: integrate only while the output is not saturated in the error's direction.
  if (!((out > hi && e > 0) || (out < lo && e < 0))) integral += e * dt;
  return std::clamp(kp * e + ki * integral, lo, hi);
}

}  // namespace clutch_hil::controller
