#include "clutch_hil/controller/config.hpp"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "clutch_hil/units/quantity.hpp"

namespace clutch_hil::controller {

namespace {
// A value that must be one of an option's names (named: a name -> its value, or none).
template <class Named>
auto named_value(const toml::node& value, Named named, const std::string& path, int line, const char* key,
                 const char* names) {
  const auto name = value.value<std::string>();
  const auto v = name ? named(*name) : std::nullopt;
  if (!v) throw std::runtime_error(fmt::format("{}:{}: {} must be {}", path, line, key, names));
  return *v;
}
}  // namespace

void load_controller_config(const std::string& path, ControllerParams& p, AdapterParams& a) {
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw std::runtime_error(fmt::format("{}:{}: {}", path, e.source().begin.line, e.description()));
  }
  // Every key with its dimension: a plain number is SI, a string carries its unit
  // ("20 psi", "45 ms"), as in the plant's config.
  using units::Dim;
  struct Key {
    const char* section;
    const char* key;
    Dim dim;
    double* target;
    bool may_be_negative = false;  // a calibrated offset (the t34 "lag" is a lead by default)
  };
  const Key keys[] = {
      {"model", "k1_fill", Dim::kFlowLaminar, &p.model.k1_fill},
      {"model", "k2_fill", Dim::kFlowTurbulent, &p.model.k2_fill},
      {"model", "k1_drain", Dim::kFlowLaminar, &p.model.k1_drain},
      {"model", "k2_drain", Dim::kFlowTurbulent, &p.model.k2_drain},
      {"model", "f0", Dim::kForce, &p.model.f0_n},
      {"model", "x_max", Dim::kLength, &p.model.x_max_m},
      {"model", "x_free", Dim::kLength, &p.model.x_free_m},
      {"model", "k_return", Dim::kStiffness, &p.model.k_return_npm},
      {"model", "k_iso", Dim::kStiffness, &p.model.k_iso_npm},
      {"model", "area", Dim::kArea, &p.model.area_m2},
      {"model", "region1", Dim::kTime, &p.model.region1_s},
      {"model", "laminar_visc_exponent", Dim::kDimensionless, &p.model.laminar_visc_exponent},  // K1 ~ fluidity^this
      {"model", "delay", Dim::kTime, &p.model.delay_s},
      {"model", "region4_tau", Dim::kTime, &p.model.region4_tau_s},
      {"shaper", "boost_pressure", Dim::kPressure, &p.shaper.boost_pa},
      {"shaper", "baseline_boost", Dim::kTime, &p.shaper.baseline_boost_s},
      {"shaper", "baseline_stroke_pressure", Dim::kPressure, &p.shaper.baseline_p_s_pa},
      {"shaper", "baseline_fill", Dim::kTime, &p.shaper.baseline_fill_s},
      {"shaper", "boost_end_x_fraction", Dim::kFraction, &p.shaper.boost_end_x_fraction},
      {"shaper", "boost_max", Dim::kTime, &p.shaper.boost_max_s},  // the adaptive boost's safety cap
      {"shaper", "first_boost_cap", Dim::kTime, &p.shaper.first_boost_cap_s},
      {"shaper", "approach_pressure", Dim::kPressure, &p.shaper.approach_pa},
      {"shaper", "approach_fill", Dim::kTime, &p.shaper.approach_fill_s},
      {"shaper", "stroke_max", Dim::kTime, &p.shaper.stroke_max_s},  // the stroke stage's longest wait for t23
      {"shaper", "boost_cap_crawl", Dim::kTime, &p.shaper.boost_cap_crawl_s},
      {"loops", "torque_phase", Dim::kTime, &p.loops.torque_phase_s},
      {"loops", "torque_law_min", Dim::kTime, &p.loops.torque_law_min_s},
      {"loops", "inertia_phase", Dim::kTime, &p.loops.inertia_phase_s},
      {"loops", "speed_change", Dim::kTime, &p.loops.speed_change_s},  // 0: inertia_phase
      {"loops", "speed_change_slip", Dim::kAngularSpeed, &p.loops.speed_change_slip_radps},
      {"loops", "speed_change_plan", Dim::kTime, &p.loops.speed_change_plan_s},  // 0: speed_change
      {"loops", "ratio_integral_leak", Dim::kTime, &p.loops.ratio_integral_leak_s},  // 0: none
      {"loops", "engine_speed_tau", Dim::kTime, &p.loops.engine_speed_tau_s},
      {"loops", "speed_change_plan_margin", Dim::kTorque, &p.loops.speed_change_plan_margin_nm},
      {"loops", "ofg_margin", Dim::kDimensionless, &p.loops.ofg_margin},  // capacity over the torque still carried
      {"loops", "torque_phase_to_plates", Dim::kTorque, &p.loops.torque_phase_to_plates_nm},
      {"loops", "live_turbine_torque_tau", Dim::kTime, &p.loops.live_turbine_torque_tau_s},
      {"loops", "ofg_overpower", Dim::kDimensionless, &p.loops.ofg_overpower},  // times the venting off-going capacity
      {"loops", "ofg_overpower_margin", Dim::kTorque, &p.loops.ofg_overpower_margin_nm},  // 0: ofg_overpower
      {"loops", "ofg_floor", Dim::kTorque, &p.loops.ofg_floor_nm},
      {"loops", "to_plates_model_lead", Dim::kTime, &p.loops.to_plates_model_lead_s},
      {"loops", "to_plates_read_fall", Dim::kTorque, &p.loops.to_plates_read_fall_nm},
      {"loops", "ofg_drag_ff", Dim::kDimensionless, &p.loops.ofg_drag_ff},  // times the draining off-going capacity
      {"loops", "ofg_drain", Dim::kTorque, &p.loops.ofg_drain_nm},
      {"loops", "ofg_drain_time", Dim::kTime, &p.loops.ofg_drain_s},
      {"loops", "ofg_drain_visc_exponent", Dim::kDimensionless, &p.loops.ofg_drain_visc_exponent},
      {"loops", "region3_drive", Dim::kPressure, &p.loops.region3_drive_pa},
      {"loops", "region3_drive_below_ceiling", Dim::kPressure, &p.loops.region3_drive_below_ceiling_pa},
      {"loops", "region3_drive_below_ceiling_margin", Dim::kTorque, &p.loops.region3_drive_below_ceiling_margin_nm,
       true},  // < 0: above the ceiling by up to that
      {"loops", "region3_drive_step_down", Dim::kPressure, &p.loops.region3_drive_step_down_pa},
      {"loops", "region3_drive_oil_band", Dim::kTemperature, &p.loops.region3_drive_oil_band_c},
      {"loops", "region3_drive_cell", Dim::kTemperature, &p.loops.region3_drive_cell_c},
      {"loops", "region3_drive_step_up", Dim::kPressure, &p.loops.region3_drive_step_up_pa},
      {"loops", "region3_drive_after_release", Dim::kTime, &p.loops.region3_drive_after_release_s},
      {"loops", "lock_pressure", Dim::kPressure, &p.loops.lock_pa},
      {"detector", "lag", Dim::kTime, &p.detector.lag_s, true},
      {"detector", "torque_phase_lag", Dim::kTime, &p.detector.torque_phase_lag_s, true},
      {"detector", "breakaway_steep", Dim::kSiOnly, &p.breakaway.steep_radps2},  // rad/s^2; 0: off
      {"detector", "t23_lag", Dim::kTime, &p.detector.t23_lag_s},
      {"detector", "onset_lag", Dim::kTime, &p.onset.lag_s, true},
      {"detector", "onset_threshold", Dim::kDimensionless, &p.onset.z},
      {"detector", "onset_shape_tc", Dim::kTime, &p.onset.shape_tc_s},      // 0: a free step + ramp
      {"detector", "onset_shape_ramp", Dim::kTime, &p.onset.shape_ramp_s},
      {"schedule", "shift_speed_base", Dim::kSpeed, &p.shift_speed_base_mps},
      {"schedule", "shift_speed_per_pedal", Dim::kSpeed, &p.shift_speed_per_pedal_mps},  // per unit of pedal
      {"adapter", "damping", Dim::kDimensionless, &a.damping},    // lambda of (3.26), s^2 per unit^2
      {"adapter", "max_step", Dim::kDimensionless, &a.max_step},  // per update, relative
      {"adapter", "fd_step", Dim::kDimensionless, &a.fd_step},    // the model's finite differences, relative
      {"adapter", "k_prior", Dim::kTime, &a.k_prior_s},           // s per unit of log K; 0: none
      {"adapter", "k_prior_residual", Dim::kTime, &a.k_prior_residual_s},  // the timing residual the prior may leave; 0: any
      {"adapter", "temperature_group", Dim::kTemperature, &a.temperature_group_c},  // degC apart; 0: one mean
  };
  for (const auto& [section, node] : root) {
    const toml::table* t = node.as_table();
    if (!t) throw std::runtime_error(fmt::format("{}: '{}' must be a [section]", path, section.str()));
    for (const auto& [key, value] : *t) {
      const std::string s(section.str()), k(key.str());
      const int line = static_cast<int>(value.source().begin.line);
      if (s == "adapter" && k == "jacobian") {
        a.jacobian.method =
            named_value(value, jacobian_method_named, path, line, "adapter.jacobian", "\"kalman\", \"rls\" or \"lms\"");
        continue;
      }
      if (s == "loops" && k == "torque_pi_waits_for_contact") {
        p.loops.torque_pi_waits_for_contact =
            named_value(value, torque_pi_wait_named, path, line, "loops.torque_pi_waits_for_contact",
                        "\"never\", \"after_approach\" or \"always\"");
        continue;
      }
      if (s == "loops" && k == "speed_change_ff") {
        p.loops.speed_change_ff =
            named_value(value, speed_change_ff_named, path, line, "loops.speed_change_ff", "\"frozen\" or \"converter\"");
        continue;
      }
      int* count = s == "adapter" && k == "every_n_shifts" ? &a.every_n_shifts
                   : s == "adapter" && k == "window_shifts" ? &a.window_shifts
                   : s == "loops" && k == "region3_drive_confirm" ? &p.loops.region3_drive_confirm
                                                            : nullptr;
      if (count) {
        const auto n = value.value_exact<int64_t>();
        if (!n || *n < 1 || *n > 100)
          throw std::runtime_error(fmt::format("{}:{}: {}.{} must be a whole number of shifts from 1 to 100", path, line, s, k));
        *count = static_cast<int>(*n);
        continue;
      }
      bool* flag = s == "strategy" && k == "adaptive"                ? &p.shaper.adaptive
                   : s == "detector" && k == "driveline_observer"  ? &p.use_driveline_observer
                   : s == "detector" && k == "t34_from_breakaway" ? &p.t34_from_breakaway
                   : s == "detector" && k == "breakaway_look_past" ? &p.breakaway.look_past
                   : s == "loops" && k == "speed_change_reaim"     ? &p.loops.speed_change_reaim
                   : s == "loops" && k == "speed_change_plan_from_reaim" ? &p.loops.speed_change_plan_from_reaim
                   : s == "loops" && k == "region3_drive_wait_checks_undriven" ? &p.loops.region3_drive_wait_checks_undriven
                   : s == "loops" && k == "to_plates_on_model_t34" ? &p.loops.to_plates_on_model_t34
                   : s == "adapter" && k == "identify_f0"         ? &a.identify_f0
                   : s == "adapter" && k == "adapt_stroke"        ? &a.adapt_stroke
                   : s == "shaper" && k == "boost_cap_from_approach" ? &p.shaper.boost_cap_from_approach
                   : s == "shaper" && k == "cap_follows_temperature" ? &p.shaper.cap_follows_temperature
                                                                   : nullptr;
      if (flag) {
        if (!value.is_boolean()) throw std::runtime_error(fmt::format("{}:{}: {}.{} must be true or false", path, line, s, k));
        *flag = *value.value<bool>();
        continue;
      }
      const Key* found = nullptr;
      for (const Key& c : keys)
        if (s == c.section && k == c.key) found = &c;
      if (!found) throw std::runtime_error(fmt::format("{}:{}: unknown key '{}.{}'", path, value.source().begin.line, s, k));
      const std::string name = s + "." + k;
      double v = 0;
      if (auto num = value.value<double>()) {
        v = *num;
      } else if (auto str = value.value<std::string>()) {
        try {
          v = units::quantity_si(*str, found->dim, name);
        } catch (const units::QuantityError& e) {
          throw std::runtime_error(fmt::format("{}:{}: {}", path, value.source().begin.line, e.what()));
        }
      } else {
        throw std::runtime_error(fmt::format("{}:{}: {} must be a number (SI) or a \"value unit\" string, {}", path,
                                             value.source().begin.line, name, units::dim_name(found->dim)));
      }
      if (!std::isfinite(v) || (v < 0 && !found->may_be_negative))
        throw std::runtime_error(fmt::format("{}:{}: {} must be a non-negative finite value", path, value.source().begin.line, name));
      if (found->dim == Dim::kFraction && v > 1)
        throw std::runtime_error(fmt::format("{}:{}: {} must be a fraction from 0 to 1 (or 0 % to 100 %)", path,
                                             value.source().begin.line, name));
      *found->target = v;
    }
  }
  if (p.model.x_free_m >= p.model.x_max_m) throw std::runtime_error(fmt::format("{}: model.x_free must be less than model.x_max", path));
  if (!(a.max_step > 0)) throw std::runtime_error(fmt::format("{}: adapter.max_step must be positive", path));
  if (!(a.fd_step > 0 && a.fd_step <= 0.4))  // 0.4: where the widening of a flat column stops
    throw std::runtime_error(fmt::format("{}: adapter.fd_step must be above 0 and at most 0.4", path));
  if (!(p.model.laminar_visc_exponent >= 0 && p.model.laminar_visc_exponent <= 2))
    throw std::runtime_error(fmt::format("{}: model.laminar_visc_exponent must be from 0 to 2", path));
  // The phases' ramps divide by their durations.
  if (!(p.loops.torque_phase_s > 0)) throw std::runtime_error(fmt::format("{}: loops.torque_phase must be positive", path));
  if (!(p.loops.ofg_margin >= 1.0))  // below 1 the off-going clutch slips while it must still hold: a flare
    throw std::runtime_error(fmt::format("{}: loops.ofg_margin must be at least 1", path));
  if (!(p.loops.inertia_phase_s > 0)) throw std::runtime_error(fmt::format("{}: loops.inertia_phase must be positive", path));
  if (!(p.loops.speed_change_slip_radps > 0))
    throw std::runtime_error(fmt::format("{}: loops.speed_change_slip must be positive", path));
  // The fill's end by the clock cannot come before the boost's (0: by the detected t23).
  if (p.shaper.baseline_fill_s > 0 && p.shaper.baseline_fill_s < p.shaper.baseline_boost_s)
    throw std::runtime_error(fmt::format("{}: shaper.baseline_fill must be 0 (the detected t23 ends the fill) or at least "
                                         "shaper.baseline_boost",
                                         path));
  if (p.onset.shape_tc_s > 0 && !(p.onset.shape_ramp_s > 0))
    throw std::runtime_error(fmt::format("{}: detector.onset_shape_ramp must be positive while detector.onset_shape_tc is", path));
}

}  // namespace clutch_hil::controller
