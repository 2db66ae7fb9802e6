// One run of the robustness campaign (thesis section 3.3.3): the plant of a config file
// and the controller, started from theta0 = (K1, K2) scaled from its calibration, learning
// over N shifts in the in-process closed loop. Prints one JSON document: every shift's
// errors (model minus detected, the adapter's e, and model minus the plant's truth), theta0,
// P_s and quality figures, and whether and when it converged. scripts/hil_campaign.py
// runs many of these in parallel and writes the report.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <nlohmann/json.hpp>

#include "closed_loop.hpp"
#include "clutch_hil/controller/config.hpp"
#include "clutch_hil/plant/config.hpp"

using namespace clutch_hil;
using nlohmann::json;

namespace {
// Converged: both errors within tol on `run` consecutive shifts; returns the shift index
// that completes the run (1-based count of shifts), or -1.
int shifts_to_converge(const std::vector<std::array<double, 2>>& e, double tol, int run) {
  int streak = 0;
  for (size_t i = 0; i < e.size(); ++i) {
    const bool ok = std::isfinite(e[i][0]) && std::isfinite(e[i][1]) && std::abs(e[i][0]) <= tol && std::abs(e[i][1]) <= tol;
    streak = ok ? streak + 1 : 0;
    if (streak >= run) return static_cast<int>(i) + 1;
  }
  return -1;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"one robustness-campaign run: plant config x initial theta0, N learning shifts"};
  std::string plant_cfg;
  double k1_scale = 1, k2_scale = 1, f0_scale = 1, tol_s = 0.005;
  int shifts = 30, run = 3;
  uint64_t seed = 1;
  bool baseline = false;
  controller::AdapterParams adapter;
  std::string jacobian = "kalman";
  std::string controller_cfg;
  app.add_option("--plant", plant_cfg, "plant config (TOML)")->required()->check(CLI::ExistingFile);
  app.add_option("--config", controller_cfg, "controller config (TOML, as the controller binary's --config); "
                 "the options below, when given, override it")->check(CLI::ExistingFile);
  app.add_option("--k1", k1_scale, "initial K1 (fill) as a multiple of the calibration")->check(CLI::Range(0.01, 100.0));
  app.add_option("--k2", k2_scale, "initial K2 (fill) as a multiple of the calibration")->check(CLI::Range(0.01, 100.0));
  app.add_option("--f0", f0_scale, "initial F0 as a multiple of the calibration")->check(CLI::Range(0.1, 10.0));
  app.add_option("--shifts", shifts, "shifts to run")->check(CLI::Range(1, 10000));
  app.add_option("--seed", seed, "sensor-noise seed");
  app.add_option("--tolerance", tol_s, "convergence: |e_t23|, |e_t34| at most this (s)")->check(CLI::PositiveNumber);
  app.add_option("--consecutive", run, "convergence: on this many consecutive shifts")->check(CLI::Range(1, 1000));
  app.add_flag("--baseline", baseline, "the calibrated fixed strategy (no learning) instead");
  app.add_option("--adapt-every", adapter.every_n_shifts, "theta0 update every n shifts (mean error of the n)")
      ->check(CLI::Range(1, 100));
  app.add_option("--jacobian", jacobian, "Jacobian learner")->check(CLI::IsMember({"kalman", "rls", "lms"}));
  app.add_option("--damping", adapter.damping, "lambda of the damped step (3.26)")->check(CLI::NonNegativeNumber);
  app.add_option("--max-step", adapter.max_step, "largest theta0 step per update, relative")->check(CLI::PositiveNumber);
  app.add_option("--window", adapter.window_shifts, "theta0 step on the mean error of the last N shifts, re-evaluated (1: the last shift's)")
      ->check(CLI::Range(1, 100));
  app.add_option("--k-prior", adapter.k_prior_s, "K1, K2 pulled toward the calibration, s per unit of log (0: no prior)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--fd-step", adapter.fd_step, "the model's finite-difference step for the Jacobian, relative")
      ->check(CLI::PositiveNumber);
  app.add_option("--k-prior-residual", adapter.k_prior_residual_s,
                 "the timing residual the K prior may leave, s (0: the prior's fixed weight)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--temperature-group", adapter.temperature_group_c,
                 "window shifts this many degC apart fitted as separate groups (0: one mean error)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--f0-prior", adapter.f0_prior_s, "identified F0 as a soft row, s per unit (0: held)")->check(CLI::NonNegativeNumber);
  app.add_flag("!--no-adapt-stroke", adapter.adapt_stroke, "the Region-2 stroke L2 held at its calibration (default: adapted with K1, K2)");
  app.add_flag("!--no-identify-f0", adapter.identify_f0, "F0 left to the bounded least-squares step, as in the thesis (default: from the inertia phase)");
  bool hold_f0 = false, robust = false;
  double boost_end_x = controller::ShaperParams{}.boost_end_x_fraction;
  double t23_lag = controller::DetectorParams{}.t23_lag_s;
  app.add_option("--boost-end-x", boost_end_x,
                 "boost lower limit in the position domain: fraction of the stroke (0: pressure domain)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--t23-lag", t23_lag, "t23 detection lag, s (its calibration depends on the boost end)")
      ->check(CLI::Range(0.0, 0.2))
      ->capture_default_str();
  double torque_phase = controller::ClosedLoopParams{}.torque_phase_s;
  app.add_option("--torque-phase", torque_phase, "torque phase: the on-coming torque's ramp to the turbine torque, s")
      ->check(CLI::Range(0.005, 0.5))
      ->capture_default_str();
  double torque_law_min = controller::ClosedLoopParams{}.torque_law_min_s;
  app.add_option("--torque-law-min", torque_law_min,
                 "the on-coming clutch keeps the torque phase's law at least this long after it began, s")
      ->check(CLI::Range(0.0, 0.5))
      ->capture_default_str();
  double ofg_margin = controller::ClosedLoopParams{}.ofg_margin;
  app.add_option("--ofg-margin", ofg_margin, "torque phase: the off-going clutch's capacity over the torque it must still carry")
      ->check(CLI::Range(1.0, 3.0))  // as the config: below 1 the off-going clutch slips while it must hold
      ->capture_default_str();
  double region3_drive_pa = controller::ClosedLoopParams{}.region3_drive_pa;
  app.add_option("--region3-drive", region3_drive_pa,
                 "the Region-3 drive's margin over the pressure at the plates, Pa (0: off; closed_loop.hpp)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  double region3_step_down_pa = controller::ClosedLoopParams{}.region3_drive_step_down_pa;
  app.add_option("--region3-drive-step-down", region3_step_down_pa,
                 "the drive's margin lost after a driven shift whose model t34 missed, Pa")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  double region3_after_release_s = controller::ClosedLoopParams{}.region3_drive_after_release_s;
  app.add_option("--region3-drive-after-release", region3_after_release_s,
                 "the drive's floor waits until the model's t34 under it comes at least this long after the off-going "
                 "clutch's release, s (0: from the declared contact)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_flag("--noise-robust", robust, "adapter settings for noisy detected times (adapter.hpp noise_robust)");
  app.add_flag("--hold-f0", hold_f0, "adapt K1 and K2 only (F0 stays at its initial value)");
  app.add_option("--gain-decay", adapter.gain_decay, "k-th step scaled by N/(N+k); 0: full steps")
      ->check(CLI::NonNegativeNumber);
  std::vector<double> oil_temps_c;
  app.add_option("--oil-temps", oil_temps_c,
                 "the plant's oil temperature of each shift in turn, degC (its sequence.oil_temperatures)")
      ->delimiter(',')
      ->check(CLI::Range(-39.0, 159.0));
  double pedal_pct = 0;
  std::string trace_path;
  app.add_option("--trace", trace_path,
                 "write every control tick of the shifts (boost to lock-up) as CSV: the plant's truth and "
                 "the controller's phase and commands");
  app.add_option("--pedal", pedal_pct, "the driver's pedal through the run, % (overrides the plant's sequence.pedal)")
      ->check(CLI::Range(1.0, 100.0));
  CLI11_PARSE(app, argc, argv);

  harness::ClosedLoopConfig cfg;
  try {
    cfg.plant = plant::load_plant_config(plant_cfg);
    if (!controller_cfg.empty()) {
      controller::AdapterParams from_file;
      controller::load_controller_config(controller_cfg, cfg.controller, from_file);
      // The file's adapter settings, but for those given on this command line.
      auto keep = [&](const char* option, auto& field, const auto& file_value) {
        if (!app.count(option)) field = file_value;
      };
      keep("--adapt-every", adapter.every_n_shifts, from_file.every_n_shifts);
      keep("--damping", adapter.damping, from_file.damping);
      keep("--max-step", adapter.max_step, from_file.max_step);
      keep("--window", adapter.window_shifts, from_file.window_shifts);
      keep("--k-prior", adapter.k_prior_s, from_file.k_prior_s);
      keep("--k-prior-residual", adapter.k_prior_residual_s, from_file.k_prior_residual_s);
      keep("--temperature-group", adapter.temperature_group_c, from_file.temperature_group_c);
      keep("--no-identify-f0", adapter.identify_f0, from_file.identify_f0);
      keep("--no-adapt-stroke", adapter.adapt_stroke, from_file.adapt_stroke);
      keep("--fd-step", adapter.fd_step, from_file.fd_step);
      if (!app.count("--jacobian")) jacobian = controller::to_string(from_file.jacobian.method);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "campaign_run: %s\n", e.what());
    return 2;
  }
  cfg.plant.sequence.repetitions = shifts;
  if (app.count("--oil-temps")) cfg.plant.sequence.oil_temperatures_c = oil_temps_c;
  if (app.count("--pedal")) cfg.plant.sequence.pedal = pedal_pct / 100.0;
  if (app.count("--boost-end-x")) cfg.controller.shaper.boost_end_x_fraction = boost_end_x;
  if (app.count("--t23-lag")) cfg.controller.detector.t23_lag_s = t23_lag;
  if (app.count("--torque-phase")) cfg.controller.loops.torque_phase_s = torque_phase;
  if (app.count("--torque-law-min")) cfg.controller.loops.torque_law_min_s = torque_law_min;
  if (app.count("--ofg-margin")) cfg.controller.loops.ofg_margin = ofg_margin;
  if (app.count("--region3-drive")) cfg.controller.loops.region3_drive_pa = region3_drive_pa;
  if (app.count("--region3-drive-step-down")) cfg.controller.loops.region3_drive_step_down_pa = region3_step_down_pa;
  if (app.count("--region3-drive-after-release")) cfg.controller.loops.region3_drive_after_release_s = region3_after_release_s;
  cfg.seed = seed;
  auto& model = cfg.controller.model;
  // The prior's reference is the calibration, not the initial condition the run starts from.
  adapter.k_ref = Eigen::Vector2d(model.k1_fill, model.k2_fill);
  model.k1_fill *= k1_scale;
  model.k2_fill *= k2_scale;
  model.f0_n *= f0_scale;
  std::vector<controller::AdapterState> log;
  if (baseline) {
    cfg.controller.shaper.adaptive = false;
  } else {
    // The learning hook starts its adapter from the controller's model, i.e. from this
    // initial condition: u and the bounds (0.25..4, F0 0.8..1.25) are relative to it, not to
    // the calibration.
    if (robust) adapter = noise_robust(adapter);
    if (hold_f0) adapter.lo[2] = adapter.hi[2] = 1.0;
    adapter.jacobian.method = *controller::jacobian_method_named(jacobian);
    cfg.after_shift = harness::learning_hook(adapter, &log);
  }
  // The trace: what a calibrator plots to see where a shift's energy, dip or flare came from.
  std::FILE* trace = nullptr;
  if (!trace_path.empty()) {
    trace = std::fopen(trace_path.c_str(), "w");
    if (!trace) {
      std::fprintf(stderr, "campaign_run: --trace %s: %s\n", trace_path.c_str(), std::strerror(errno));
      return 2;
    }
    std::fprintf(trace,
                 "shift,t_s,phase,onc_cmd_pa,ofg_cmd_pa,onc_chamber_pa,onc_region,onc_torque_nm,onc_slip_radps,"
                 "ofg_torque_nm,ofg_slip_radps,ofg_chamber_pa,ofg_capacity_nm,turbine_torque_nm,shaft_torque_nm,engine_torque_nm,"
                 "seen_ofg_slip_radps,model_region,model_x_m,detected_t23_s,detected_t34_s,ratio_seen,ratio_ref,ratio_integral_pa\n");
    // After the plant's truth, what the controller saw and concluded at that tick: the
    // off-going slip from its speed frames (what the breakaway is found on), the model's
    // region and piston, the detected t23 / t34 once set (-1 before; from the shift's start),
    // and the speed-ratio loop: the ratio seen, its reference (-1 before the inertia phase)
    // and the PI's integral (Pa).
    const double ratio_1 = cfg.controller.driveline.ratio_1;
    const double ki_ratio_pas = cfg.controller.loops.ki_ratio_pas;
    cfg.on_tick = [trace, ratio_1, ki_ratio_pas](const plant::PlantSim& sim, const controller::ControllerState& cs,
                                                 const controller::ControllerInputs& in) {
      if (cs.phase < controller::Phase::kBoost || cs.phase > controller::Phase::kLockUp) return;
      const plant::Outputs o = sim.truth();
      const auto from_start = [&](double t_s) { return t_s < 0 ? -1.0 : t_s - cs.current.start_s; };
      const bool inertia = cs.phase >= controller::Phase::kInertia;  // the reference is the inertia phase's
      std::fprintf(trace, "%d,%.4f,%d,%.0f,%.0f,%.0f,%d,%.2f,%.2f,%.2f,%.2f,%.0f,%.2f,%.2f,%.2f,%.2f,%.2f,%d,%.6f,%.4f,%.4f,%.4f,%.4f,%.0f\n",
                   cs.current.index, in.t_s, static_cast<int>(cs.phase), cs.onc_cmd_pa, cs.ofg_cmd_pa,
                   o.onc.chamber_pa, o.onc.region, o.onc.torque_nm, o.onc.slip_radps, o.ofg.torque_nm,
                   o.ofg.slip_radps, o.ofg.chamber_pa, o.ofg.capacity_nm, o.turbine_torque_nm, o.shaft_torque_nm, o.engine_torque_nm,
                   in.turbine_radps - ratio_1 * in.output_radps, cs.est.region, cs.est.x_m,
                   from_start(cs.detector.t23_s), from_start(cs.detector.t34_s),
                   in.turbine_radps / std::max(1.0, in.output_radps), inertia ? cs.ratio_ref : -1.0,
                   ki_ratio_pas * cs.ratio_pi.integral);
    };
  }
  harness::ClosedLoopResult res;
  const auto wall0 = std::chrono::steady_clock::now();
  try {
    res = harness::run_closed_loop(cfg);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "campaign_run: %s\n", e.what());
    return 1;
  }

  if (trace) std::fclose(trace);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  json out;
  out["plant"] = plant_cfg;
  out["initial"] = {{"k1", k1_scale}, {"k2", k2_scale}, {"f0", f0_scale}};
  out["strategy"] = baseline ? "baseline" : "adaptive";
  out["seed"] = seed;
  // What the controller ran with, for the record (the config file's values and the overrides).
  const auto& loops = cfg.controller.loops;
  out["controller"] = {{"config", controller_cfg.empty() ? json(nullptr) : json(controller_cfg)},
                       {"torque_phase_s", loops.torque_phase_s},
                       {"torque_law_min_s", loops.torque_law_min_s},
                       {"torque_pi_waits_for_contact", controller::to_string(loops.torque_pi_waits_for_contact)},
                       {"ofg_margin", loops.ofg_margin},
                       {"ofg_drag_ff", loops.ofg_drag_ff},
                       {"ofg_overpower", loops.ofg_overpower},
                       {"ofg_overpower_margin_nm", loops.ofg_overpower_margin_nm},
                       {"to_plates_on_model_t34", loops.to_plates_on_model_t34},
                       {"to_plates_model_lead_s", loops.to_plates_model_lead_s},
                       {"to_plates_read_fall_nm", loops.to_plates_read_fall_nm},
                       {"region3_drive_pa", loops.region3_drive_pa},
                       {"region3_drive_below_ceiling_pa", loops.region3_drive_below_ceiling_pa},
                       {"region3_drive_below_ceiling_margin_nm", loops.region3_drive_below_ceiling_margin_nm},
                       {"region3_drive_step_down_pa", loops.region3_drive_step_down_pa},
                       {"region3_drive_step_up_pa", loops.region3_drive_step_up_pa},
                       {"region3_drive_confirm", loops.region3_drive_confirm},
                       {"region3_drive_oil_band_c", loops.region3_drive_oil_band_c},
                       {"region3_drive_cell_c", loops.region3_drive_cell_c},
                       {"region3_drive_after_release_s", loops.region3_drive_after_release_s},
                       {"region3_drive_wait_checks_undriven", loops.region3_drive_wait_checks_undriven},
                       {"speed_change_s", loops.speed_change_s},
                       {"speed_change_reaim", loops.speed_change_reaim},
                       {"speed_change_ff", controller::to_string(loops.speed_change_ff)},
                       {"speed_change_plan_s", loops.speed_change_plan_s},
                       {"speed_change_plan_from_reaim", loops.speed_change_plan_from_reaim},
                       {"ratio_integral_leak_s", loops.ratio_integral_leak_s},
                       {"speed_change_plan_margin_nm", loops.speed_change_plan_margin_nm},
                       {"boost_end_x_fraction", cfg.controller.shaper.boost_end_x_fraction},
                       {"first_boost_cap_s", cfg.controller.shaper.first_boost_cap_s},
                       {"stroke_max_s", cfg.controller.shaper.stroke_max_s},
                       {"boost_cap_crawl_s", cfg.controller.shaper.boost_cap_crawl_s},
                       {"boost_cap_from_approach", cfg.controller.shaper.boost_cap_from_approach},
                       {"cap_follows_temperature", cfg.controller.shaper.cap_follows_temperature},
                       {"approach_pa", cfg.controller.shaper.approach_pa},
                       {"approach_fill_s", cfg.controller.shaper.approach_fill_s},
                       {"t23_lag_s", cfg.controller.detector.t23_lag_s},
                       {"adapter_window_shifts", adapter.window_shifts},
                       {"adapter_k_prior_s", adapter.k_prior_s},
                       {"adapter_k_prior_residual_s", adapter.k_prior_residual_s},
                       {"adapter_temperature_group_c", adapter.temperature_group_c},
                       {"adapter_adapt_stroke", adapter.adapt_stroke},
                       {"adapter_fd_step", adapter.fd_step},
                       {"adapter_jacobian", jacobian},
                       {"baseline_boost_s", cfg.controller.shaper.baseline_boost_s},
                       {"baseline_stroke_pressure_pa", cfg.controller.shaper.baseline_p_s_pa},
                       {"baseline_fill_s", cfg.controller.shaper.baseline_fill_s}};
  out["rejected_frames"] = res.rejected_frames;
  out["sim_s"] = res.sim_s;  // simulated, and the wall time it took (lockstep speed in process)
  out["wall_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const plant::ClutchParams& onc = cfg.plant.onc;
  // The plant's effective F0 in the low-order model's convention: the force the return
  // spring needs at the plates is what (2.14) calls F0.
  out["plant_f0_n"] = onc.f0_n;
  out["plant_stroke_m"] = onc.x_max_m - onc.x_free_m;  // its Region-2 stroke, what the adapter's L2 models
  out["plant_pedal"] = cfg.plant.sequence.pedal;  // 0..1
  out["plant_oil_temperatures_c"] = cfg.plant.sequence.oil_temperatures_c.empty()
                                        ? std::vector<double>{cfg.plant.oil.temperature_c}
                                        : cfg.plant.sequence.oil_temperatures_c;
  std::vector<std::array<double, 2>> e_meas, e_true;
  json shifts_j = json::array();
  size_t upd = 0;
  for (const auto& s : res.shifts) {
    const auto& m = s.summary;
    json j;
    j["index"] = m.index;
    j["aborted"] = m.aborted;
    if (m.aborted) j["abort_reason"] = m.abort_reason;
    const bool have = !m.aborted && m.t23_s >= 0 && m.t34_s >= 0 && m.t23_hat_s >= 0 && m.t34_hat_s >= 0;
    const double et23 = have ? s.e_t23_s : nan, et34 = have ? s.e_t34_s : nan;
    const double tt23 = have && s.truth.t23_s >= 0 ? m.t23_hat_s - (s.truth.t23_s - m.start_s) : nan;
    const double tt34 = have && s.truth.t34_s >= 0 ? m.t34_hat_s - (s.truth.t34_s - m.start_s) : nan;
    e_meas.push_back({et23, et34});
    e_true.push_back({tt23, tt34});
    auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
    j["e_t23_s"] = num(et23);
    j["e_t34_s"] = num(et34);
    j["e_true_t23_s"] = num(tt23);
    j["e_true_t34_s"] = num(tt34);
    j["det_err_t23_s"] = num(m.t23_s >= 0 && s.truth.t23_s >= 0 ? s.det_err_t23_s : nan);
    // The onset the control acted on (det_err_t23_s is the refined one, the adapter's).
    j["det_err_t23_declared_s"] =
        num(m.t23_declared_s >= 0 && s.truth.t23_s >= 0 ? m.start_s + m.t23_declared_s - s.truth.t23_s : nan);
    j["det_err_t34_s"] = num(m.t34_s >= 0 && s.truth.t34_s >= 0 ? s.det_err_t34_s : nan);
    j["oil_temperature_c"] = s.truth.oil_temperature_c;
    // The off-going clutch's breakaway after the on-coming piston reached the plates (the
    // plant's truth): a tie-up where positive, the time t34 is read late by where the
    // breakaway decides it (shift_controller.cpp).
    j["tie_up_s"] = num(s.truth.ofg_release_s >= 0 && s.truth.t34_s >= 0 ? s.truth.ofg_release_s - s.truth.t34_s : nan);
    j["torque_phase_to_plates"] = m.torque_phase_to_plates;
    j["handed_over_on_model"] = m.handed_over_on_model;
    j["stroke_pressure_pa"] = m.stroke_pressure_pa;
    j["boost_time_s"] = m.boost_time_s;
    j["fill_overdue"] = m.fill_overdue;
    j["over_boost_s"] = num(s.over_boost_s);  // positive: the boost still on at the contact
    j["region3_drive_pa"] = num(m.region3_driven ? m.region3_drive_margin_pa : nan);  // null: not driven
    j["shift_time_s"] = num(m.shift_time_s);
    j["fill_delay_s"] = num(s.truth.t23_s >= 0 ? s.truth.t23_s - m.start_s : nan);
    j["torque_dip_nm"] = m.torque_dip_nm;
    j["torque_peak_nm"] = m.torque_peak_nm;
    j["turbine_flare_radps"] = m.turbine_flare_radps;
    j["clutch_energy_j"] = m.clutch_energy_j;
    // The same figures from the plant's truth (closed_loop.hpp TruthQuality): the report's.
    j["true_torque_dip_nm"] = s.truth_quality.torque_dip_nm;
    j["true_torque_peak_nm"] = s.truth_quality.torque_peak_nm;
    j["true_clutch_energy_j"] = s.truth_quality.clutch_energy_j;
    j["true_clutch_energy_to_inertia_j"] = s.truth_quality.clutch_energy_to_inertia_j;
    j["true_clutch_energy_ofg_held_j"] = s.truth_quality.clutch_energy_ofg_held_j;
    // The plant's event times from the shift's start: the plates, the off-going clutch's
    // breakaway (the speed change's start), lock-up.
    auto since_start = [&](double t_s) { return num(t_s >= 0 ? t_s - m.start_s : nan); };
    j["true_t34_s"] = since_start(s.truth.t34_s);
    j["true_breakaway_s"] = since_start(s.truth.ofg_release_s);
    j["true_ofg_first_slip_s"] = since_start(s.truth.ofg_first_slip_s);  // before the breakaway: a flare
    j["true_lockup_s"] = since_start(s.truth.lockup_s);
    j["true_speed_change_s"] =
        num(s.truth.ofg_release_s >= 0 && s.truth.lockup_s >= 0 ? s.truth.lockup_s - s.truth.ofg_release_s : nan);
    // theta0 after this shift's learning (the adapter logs one state per update).
    if (!baseline && have && upd < log.size()) ++upd;
    const controller::Theta0 th = upd > 0 ? controller::Theta0(log[upd - 1].calibration.cwiseProduct(log[upd - 1].u))
                                          : controller::Theta0(model.k1_fill, model.k2_fill, model.f0_n, controller::region2_stroke_m(model));
    j["k1"] = th[0];
    j["k2"] = th[1];
    j["f0_n"] = th[2];
    j["stroke_m"] = th[3];
    shifts_j.push_back(j);
  }
  out["shifts"] = shifts_j;
  out["criterion"] = {{"tolerance_s", tol_s}, {"consecutive", run}};
  const int n_meas = shifts_to_converge(e_meas, tol_s, run), n_true = shifts_to_converge(e_true, tol_s, run);
  out["converged"] = n_meas > 0;
  out["shifts_to_converge"] = n_meas > 0 ? json(n_meas) : json(nullptr);
  out["converged_truth"] = n_true > 0;
  out["shifts_to_converge_truth"] = n_true > 0 ? json(n_true) : json(nullptr);
  std::cout << out.dump() << "\n";
  return 0;
}
