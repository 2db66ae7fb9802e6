#include "clutch_hil/plant/params.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

namespace clutch_hil::plant {
namespace {
void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}
void positive(double v, const std::string& name) {
  require(std::isfinite(v) && v > 0, fmt::format("{} must be a positive number (got {})", name, v));
}
void non_negative(double v, const std::string& name) {
  require(std::isfinite(v) && v >= 0, fmt::format("{} must be >= 0 (got {})", name, v));
}

void validate_clutch(const ClutchParams& c, const std::string& n) {
  positive(c.area_m2, n + ".area");
  positive(c.x_max_m, n + ".x_max");
  positive(c.x_free_m, n + ".x_free");
  require(c.x_free_m < c.x_max_m, fmt::format("{}.x_free ({} m) must be less than {}.x_max ({} m)", n, c.x_free_m, n, c.x_max_m));
  positive(c.k_return_npm, n + ".k_return");
  positive(c.k_iso_npm, n + ".k_iso");
  require(c.f0_n > c.k_return_npm * c.x_max_m,
          fmt::format("{}.f0 ({} N) must exceed k_return * x_max ({} N): the return spring needs a preload at rest", n,
                      c.f0_n, c.k_return_npm * c.x_max_m));
  positive(c.mass_kg, n + ".mass");
  non_negative(c.damping_nspm, n + ".damping");
  positive(c.bulk_modulus_pa, n + ".bulk_modulus");
  positive(c.dead_volume_m3, n + ".dead_volume");
  non_negative(c.drainable_m3, n + ".drainable_volume");
  require(c.drainable_m3 < c.dead_volume_m3, fmt::format("{}.drainable_volume must be less than {}.dead_volume", n, n));
  positive(c.drain_time_s, n + ".drain_time");
  non_negative(c.leak_m3pspa, n + ".leak");
  non_negative(c.k1_fill, n + ".k1_fill");
  non_negative(c.k2_fill, n + ".k2_fill");
  non_negative(c.k1_drain, n + ".k1_drain");
  non_negative(c.k2_drain, n + ".k2_drain");
  require(c.k1_fill + c.k2_fill > 0, n + ".k1_fill and k2_fill cannot both be zero");
  require(c.k1_drain + c.k2_drain > 0, n + ".k1_drain and k2_drain cannot both be zero");
  positive(c.sqrt_transition_pa, n + ".sqrt_transition");
  non_negative(c.vfs_delay_s, n + ".vfs_delay");
  positive(c.vfs_tau_s, n + ".vfs_tau");
  positive(c.mu_static, n + ".mu_static");
  positive(c.mu_slip, n + ".mu_slip");
  non_negative(c.mu_slope, n + ".mu_slope");
  require(c.mu_static >= c.mu_slip, fmt::format("{}.mu_static must be >= {}.mu_slip", n, n));
  positive(c.mu_slip_ref_radps, n + ".mu_slip_ref");
  positive(c.radius_m, n + ".radius");
  require(c.faces > 0 && c.faces <= 32, fmt::format("{}.faces must be 1..32 (got {})", n, c.faces));
}
}  // namespace

ClutchParams PlantParams::default_off_going() {
  ClutchParams c;
  // The 1st-gear clutch: a little larger, a stiffer pack, released against line pressure.
  c.area_m2 = 0.009;
  c.x_max_m = 1.8e-3;
  c.x_free_m = 0.5e-3;
  c.f0_n = 1000.0;
  c.k_return_npm = 70.0e3;
  c.k1_drain = 8.0e-11;
  c.k2_drain = 6.0e-8;
  return c;
}

void validate(const PlantParams& p) {
  validate_clutch(p.onc, "onc");
  validate_clutch(p.ofg, "ofg");
  require(p.oil.temperature_c > -40 && p.oil.temperature_c < 160,
          fmt::format("oil.temperature must be in (-40, 160) degC (got {})", p.oil.temperature_c));
  positive(p.oil.viscosity_ref_pas, "oil.viscosity_ref");
  non_negative(p.oil.viscosity_b_k, "oil.viscosity_b");
  positive(p.oil.line_pressure_pa, "oil.line_pressure");
  const DrivelineParams& d = p.driveline;
  positive(d.engine_inertia_kgm2, "driveline.engine_inertia");
  positive(d.turbine_inertia_kgm2, "driveline.turbine_inertia");
  positive(d.output_inertia_kgm2, "driveline.output_inertia");
  positive(d.ratio_1, "driveline.ratio_1");
  positive(d.ratio_2, "driveline.ratio_2");
  require(d.ratio_1 > d.ratio_2, "driveline.ratio_1 must be greater than driveline.ratio_2 (an upshift)");
  positive(d.final_drive, "driveline.final_drive");
  positive(d.shaft_stiffness_nmprad, "driveline.shaft_stiffness");
  non_negative(d.shaft_damping_nmsprad, "driveline.shaft_damping");
  positive(d.vehicle_mass_kg, "driveline.vehicle_mass");
  positive(d.wheel_radius_m, "driveline.wheel_radius");
  non_negative(d.rolling_coeff, "driveline.rolling_coeff");
  non_negative(d.drag_area_m2, "driveline.drag_area");
  non_negative(d.tc_capacity_nms2, "driveline.tc_capacity");
  require(d.tc_stall_torque_ratio >= 1, "driveline.tc_stall_torque_ratio must be >= 1");
  require(d.tc_coupling_sr > 0 && d.tc_coupling_sr < 1, "driveline.tc_coupling_sr must be in (0, 1)");
  require(d.engine_map_speed_radps.size() >= 2 && d.engine_map_speed_radps.size() == d.engine_map_torque_nm.size(),
          "driveline.engine_map_speed and engine_map_torque must have the same length, at least 2");
  for (size_t i = 1; i < d.engine_map_speed_radps.size(); ++i)
    require(d.engine_map_speed_radps[i] > d.engine_map_speed_radps[i - 1], "driveline.engine_map_speed must increase");
  require(p.sensors.speed_teeth >= 4 && p.sensors.speed_teeth <= 1000, "sensors.speed_teeth must be 4..1000");
  positive(p.sensors.observer_tau_s, "sensors.observer_tau");
  non_negative(p.sensors.observer_noise_nm, "sensors.observer_noise");
  non_negative(p.sensors.edge_jitter_s, "sensors.edge_jitter");
  non_negative(p.sensors.tooth_error, "sensors.tooth_error");
  positive(p.integrator.rel_tol, "integrator.rel_tol");
  positive(p.integrator.abs_tol_scale, "integrator.abs_tol_scale");
  positive(p.integrator.max_step_s, "integrator.max_step");
  require(p.sequence.pedal > 0 && p.sequence.pedal <= 1, "sequence.pedal must be in (0, 1]");
  positive(p.sequence.start_speed_mps, "sequence.start_speed");
  require(p.sequence.repetitions >= 1, "sequence.repetitions must be >= 1");
  positive(p.sequence.settle_s, "sequence.settle");
  positive(p.sequence.reset_s, "sequence.reset");
  positive(p.sequence.shift_timeout_s, "sequence.shift_timeout");
  for (size_t i = 0; i < p.sequence.oil_temperatures_c.size(); ++i) {
    const double t = p.sequence.oil_temperatures_c[i];
    require(std::isfinite(t) && t > -40 && t < 160,
            fmt::format("sequence.oil_temperatures[{}] must be in (-40, 160) degC (got {})", i, t));
  }
  positive(p.tick_s, "tick");
  positive(p.frame_period_s, "frame_period");
  const double ratio = p.frame_period_s / p.tick_s;
  require(std::abs(ratio - std::round(ratio)) < 1e-9 && ratio >= 1, "frame_period must be a whole number of ticks");
}

double oil_temperature_of_repetition_c(const PlantParams& p, int index) {
  const auto& list = p.sequence.oil_temperatures_c;
  if (list.empty()) return p.oil.temperature_c;
  return list[static_cast<size_t>(std::max(index, 0)) % list.size()];
}

double stroke_pressure_low_pa(const ClutchParams& c) { return (c.f0_n - c.k_return_npm * c.x_max_m) / c.area_m2; }
double stroke_pressure_high_pa(const ClutchParams& c) { return (c.f0_n + c.k_iso_npm * c.x_free_m) / c.area_m2; }

double viscosity_pas(const OilParams& o) {
  const double t = o.temperature_c + 273.15, t_ref = 80.0 + 273.15;
  return o.viscosity_ref_pas * std::exp(o.viscosity_b_k * (1.0 / t - 1.0 / t_ref));
}

}  // namespace clutch_hil::plant
