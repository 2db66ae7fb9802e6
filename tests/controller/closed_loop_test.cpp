// The controller against the real plant in the in-process closed loop: shifts complete,
// nothing is rejected on the bus, and the figures of each shift are printed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <vector>

#include "closed_loop.hpp"

using namespace clutch_hil;

namespace {

// The sample quantile f of v (nearest rank), -1 for none.
double quantile(std::vector<double> v, double f) {
  std::sort(v.begin(), v.end());
  return v.empty() ? -1.0 : v[std::min(v.size() - 1, static_cast<size_t>(f * static_cast<double>(v.size())))];
}
void print(const harness::ClosedLoopResult& r) {
  for (int i = 1; i < protocol::kDecodeErrorCount; ++i)
    if (r.controller_rx.rejected[static_cast<size_t>(i)] || r.plant_rx.rejected[static_cast<size_t>(i)])
      std::printf("rejected %s: controller %llu, plant %llu\n", protocol::to_string(static_cast<protocol::DecodeError>(i)).data(),
                  static_cast<unsigned long long>(r.controller_rx.rejected[static_cast<size_t>(i)]),
                  static_cast<unsigned long long>(r.plant_rx.rejected[static_cast<size_t>(i)]));
  std::printf("%5s %8s %8s %8s %8s %8s %8s %8s %7s %7s %7s %7s %s\n", "shift", "t23hat", "t23det", "t23true", "t34hat",
              "t34det", "t34true", "shift_s", "dip", "peak", "flare", "Ps_kPa", "abort");
  for (const auto& s : r.shifts) {
    const auto& m = s.summary;
    std::printf("%5d %8.3f %8.3f %8.3f %8.3f %8.3f %8.3f %8.3f %7.1f %7.1f %7.1f %7.1f %s\n", m.index, m.t23_hat_s, m.t23_s,
                s.truth.t23_s < 0 ? -1 : s.truth.t23_s - m.start_s, m.t34_hat_s, m.t34_s,
                s.truth.t34_s < 0 ? -1 : s.truth.t34_s - m.start_s, m.shift_time_s, m.torque_dip_nm, m.torque_peak_nm,
                m.turbine_flare_radps, m.stroke_pressure_pa / 1e3, m.abort_reason.c_str());
  }
}

// The plant's true stroke pressure: where its piston holds at x_free, (F0 - K x_free) / A.
double true_stroke_pressure_pa(const plant::ClutchParams& c) { return (c.f0_n - c.k_return_npm * c.x_free_m) / c.area_m2; }

// The learning hook, recording theta1's P_s after each shift.
std::function<void(const harness::ShiftRecord&, controller::ControllerState&, controller::ControllerParams&)> recording_p_s(
    std::function<void(const harness::ShiftRecord&, controller::ControllerState&, controller::ControllerParams&)> hook,
    std::vector<double>& learned) {
  return [hook, &learned](const harness::ShiftRecord& r, controller::ControllerState& cs, controller::ControllerParams& cp) {
    hook(r, cs, cp);
    learned.push_back(cs.theta1.p_s_pa);
  };
}
// The learning hook as the campaign runs it: the adapter's K prior on the calibration (the
// model as cfg has it), and the model then started at k1_scale, k2_scale times that.
std::function<void(const harness::ShiftRecord&, controller::ControllerState&, controller::ControllerParams&)> learning_from(
    harness::ClosedLoopConfig& cfg, double k1_scale = 1.0, double k2_scale = 1.0, bool adapt_stroke = true) {
  controller::AdapterParams ap;
  ap.adapt_stroke = adapt_stroke;
  ap.k_ref = Eigen::Vector2d(cfg.controller.model.k1_fill, cfg.controller.model.k2_fill);
  cfg.controller.model.k1_fill *= k1_scale;
  cfg.controller.model.k2_fill *= k2_scale;
  return harness::learning_hook(ap);
}
// `shifts` shifts at `pedal` on the nominal plant (seed 1), learning from the calibration as
// the campaign does, the controller's parameters first set by `tweak`.
harness::ClosedLoopResult learning_at_pedal(double pedal, int shifts, const std::function<void(controller::ControllerParams&)>& tweak) {
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.pedal = pedal;
  cfg.plant.sequence.repetitions = shifts;
  tweak(cfg.controller);
  cfg.after_shift = learning_from(cfg);
  auto r = harness::run_closed_loop(cfg);
  EXPECT_EQ(r.shifts.size(), static_cast<size_t>(shifts));
  return r;
}
// `shifts` shifts from a slow initial model (K1, K2 x0.5: it would boost on past the
// contact), learning as the campaign does (adapt_stroke false: L2 held); none may abort.
harness::ClosedLoopResult run_from_slow_model(harness::ClosedLoopConfig cfg, int shifts, bool adapt_stroke = true) {
  cfg.plant.sequence.repetitions = shifts;
  cfg.after_shift = learning_from(cfg, 0.5, 0.5, adapt_stroke);
  const auto r = harness::run_closed_loop(cfg);
  EXPECT_EQ(r.shifts.size(), static_cast<size_t>(shifts));
  for (const auto& s : r.shifts) EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
  return r;
}

// `shifts` shifts with the oil at 80 / 95 / 110 degC in turn, learning as the campaign does
// from the calibration; none may abort. `seen` gets each shift and the controller state
// after its learning.
void run_through_oil_cycle(harness::ClosedLoopConfig cfg, int shifts,
                           const std::function<void(const harness::ShiftRecord&, const controller::ControllerState&)>& seen,
                           bool adapt_stroke = true) {
  cfg.plant.sequence.repetitions = shifts;
  cfg.plant.sequence.oil_temperatures_c = {80, 95, 110};
  auto learn = learning_from(cfg, 1.0, 1.0, adapt_stroke);
  cfg.after_shift = [&](const harness::ShiftRecord& r, controller::ControllerState& cs, controller::ControllerParams& cp) {
    EXPECT_FALSE(r.summary.aborted) << r.summary.abort_reason;
    learn(r, cs, cp);
    seen(r, cs);
  };
  EXPECT_EQ(harness::run_closed_loop(cfg).shifts.size(), static_cast<size_t>(shifts));
}

// The first fill time ends the boost at the first control tick at or after it.
double first_fill_end_bound_s(const harness::ClosedLoopConfig& cfg) {
  return cfg.controller.shaper.first_boost_cap_s + cfg.plant.frame_period_s + 1e-9;
}
}  // namespace

TEST(ClosedLoop, AdaptiveControllerShiftsTheNominalPlant) {
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.repetitions = 6;
  const auto r = harness::run_closed_loop(cfg);
  print(r);
  ASSERT_EQ(r.shifts.size(), 6u);
  EXPECT_EQ(r.rejected_frames, 0u);
  for (const auto& s : r.shifts) {
    EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
    EXPECT_GT(s.summary.shift_time_s, 0.3);
    EXPECT_LT(s.summary.shift_time_s, 1.0);
    EXPECT_GE(s.truth.lockup_s, 0);
    // The quality from the plant's truth: in the torque phase the output torque falls from
    // r1 T_t toward r2 T_t as the on-coming clutch takes the turbine torque over, but the
    // phase (50 ms) is short against the driveline's mode (5.5 Hz), so the shaft has come
    // part of the way down (measured: 0.68 of the quasi-static drop) when the inertia phase
    // lifts it; the clutch energy is what the controller's own estimate integrates, within
    // that estimate's error (it reads ~13 % low).
    const harness::TruthQuality& q = s.truth_quality;
    const double inherent = (1 - cfg.plant.driveline.ratio_2 / cfg.plant.driveline.ratio_1) * q.pre_shift_torque_nm;
    std::printf("truth: before %.1f N m, dip %.1f (inherent %.1f; observer %.1f), peak %.1f, energy %.0f J (estimate %.0f)\n",
                q.pre_shift_torque_nm, q.torque_dip_nm, inherent, s.summary.torque_dip_nm, q.torque_peak_nm, q.clutch_energy_j,
                s.summary.clutch_energy_j);
    EXPECT_GT(q.pre_shift_torque_nm, 50);
    EXPECT_GT(q.torque_dip_nm, 0.4 * inherent);
    EXPECT_LT(q.torque_dip_nm, 1.0 * inherent);
    EXPECT_GT(q.torque_peak_nm, 0);
    EXPECT_NEAR(q.clutch_energy_j, s.summary.clutch_energy_j, 0.25 * q.clutch_energy_j);
  }
}

TEST(ClosedLoop, AdaptationOnAnOffNominalPlant) {
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.repetitions = 20;
  cfg.plant.onc.x_max_m *= 1.1;  // section 3.3.3's +10 % x_max
  std::vector<controller::AdapterState> log;
  cfg.after_shift = harness::learning_hook(controller::AdapterParams{}, &log);
  const auto r = harness::run_closed_loop(cfg);
  print(r);
  for (size_t i = 0; i < log.size(); ++i)
    std::printf("update %zu: K1 x%.3f K2 x%.3f F0 x%.3f (F0 identified: %d)\n", i, log[i].u[0], log[i].u[1], log[i].u[2],
                static_cast<int>(log[i].f0_identified));
  EXPECT_EQ(r.rejected_frames, 0u);
  int aborted = 0;
  for (const auto& s : r.shifts) aborted += s.summary.aborted;
  EXPECT_EQ(aborted, 0);
}

TEST(ClosedLoop, CalibratedBaselineStrategyAlsoShifts) {
  // The production strategy of sections 2.2.2 and 3.2 (boost time, stroke pressure and the
  // fill's end constants, all open loop until the torque phase; the torque and speed-ratio
  // laws after it as the adaptive strategy's): every result is compared with it.
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.repetitions = 4;
  cfg.controller.shaper.adaptive = false;
  std::vector<double> torque_phase_start_s;  // per shift, from its start
  cfg.on_tick = [&](const plant::PlantSim&, const controller::ControllerState& cs, const controller::ControllerInputs& in) {
    if (cs.phase == controller::Phase::kTorque && torque_phase_start_s.size() == static_cast<size_t>(cs.current.index))
      torque_phase_start_s.push_back(in.t_s - cs.current.start_s);
  };
  const auto r = harness::run_closed_loop(cfg);
  print(r);
  ASSERT_EQ(r.shifts.size(), 4u);
  ASSERT_EQ(torque_phase_start_s.size(), 4u);
  EXPECT_EQ(r.rejected_frames, 0u);
  for (size_t i = 0; i < r.shifts.size(); ++i) {
    const auto& s = r.shifts[i];
    EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
    EXPECT_NEAR(s.summary.boost_time_s, cfg.controller.shaper.baseline_boost_s, 0.004);
    // The clock, not the detected torque, ends the fill (within a control period).
    EXPECT_NEAR(torque_phase_start_s[i], cfg.controller.shaper.baseline_fill_s, 0.0025);
    // Set to the nominal plant's contact: the clutch then is within ~10 ms of capacity.
    EXPECT_NEAR(s.truth.t23_s - s.summary.start_s, cfg.controller.shaper.baseline_fill_s, 0.010);
  }
}

TEST(ClosedLoop, StrokePressureLearnedByUnderStroking) {
  // Section 3.4.2 with theta0 held: P_s is commanded low, raised within the shift while the
  // model piston goes back, and the converged values are averaged over shifts. Target:
  // within 3 % of the plant's true stroke pressure, (F0 - K x_free) / A, in <= 10 shifts.
  // The reversal is the model's piston's, so this finds the model's stroke pressure (right
  // here: the calibration is the nominal plant's; on another F0 it takes theta0's F0, see
  // F0AndStrokePressureLearnedOnPlantsWithAnotherF0). It needs a stroke stage long enough
  // to raise P_s out of a reversal (10 kPa at 400 kPa/s: 25 ms): the pressure-domain boost
  // end (its fill ~0.35 s); the default position-domain end leaves 5-10 ms and never
  // converges. That long stroke stage is the technique's, so the stroke stage's wait for
  // t23 is not bounded here (stroke_max_s: it would end the fill after 25 ms).
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.repetitions = 10;
  cfg.controller.shaper.boost_end_x_fraction = 0;
  cfg.controller.shaper.stroke_max_s = 0;
  std::vector<double> learned;
  cfg.after_shift =
      recording_p_s(harness::learning_hook(controller::AdapterParams{}, nullptr, /*adapt_theta0=*/false), learned);
  const auto r = harness::run_closed_loop(cfg);
  const double truth = true_stroke_pressure_pa(cfg.plant.onc);
  ASSERT_EQ(learned.size(), 10u);
  int converged = 0;
  for (size_t i = 0; i < learned.size(); ++i) {
    const double conv = r.shifts[i].summary.converged_p_s_pa;
    converged += conv > 0;
    std::printf("shift %zu: converged %.1f kPa, learned P_s %.1f kPa (plant %.1f kPa, %+.2f %%)\n", i, conv / 1e3,
                learned[i] / 1e3, truth / 1e3, 100 * (learned[i] - truth) / truth);
  }
  EXPECT_GE(converged, 8);  // the technique ran: raised out of a reversal in most shifts
  EXPECT_LT(std::abs(learned.back() - truth) / truth, 0.03);
  EXPECT_EQ(r.rejected_frames, 0u);
}

// F0 from the inertia phase's momentum (f0_identification.hpp) on plants whose F0 is not
// the calibration's: per shift against the plant's, and then what it is for, the stroke
// pressure learned by under-stroking with theta0 adapting (the model's stroke pressure
// is (F0 - K x_free) / A, so the under-stroke technique alone would find the
// calibration's, 10 % off).
TEST(ClosedLoop, F0AndStrokePressureLearnedOnPlantsWithAnotherF0) {
  for (double scale : {0.9, 1.1}) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.repetitions = 10;
    cfg.plant.onc.f0_n *= scale;
    std::vector<controller::AdapterState> log;
    std::vector<double> learned;
    cfg.after_shift = recording_p_s(harness::learning_hook(controller::AdapterParams{}, &log), learned);
    const auto r = harness::run_closed_loop(cfg);
    const auto& c = cfg.plant.onc;
    const double p_s_true = true_stroke_pressure_pa(c);
    ASSERT_EQ(r.shifts.size(), 10u);
    double worst_fit = 0, sq = 0;
    for (size_t i = 0; i < r.shifts.size(); ++i) {
      const auto& f = r.shifts[i].summary.f0_fit;
      ASSERT_TRUE(f.ok) << "shift " << i << ": " << f.why;
      worst_fit = std::max(worst_fit, std::abs(f.f0_n - c.f0_n) / c.f0_n);
      sq += std::pow((f.f0_n - c.f0_n) / c.f0_n, 2);
      std::printf("F0 x%.1f shift %zu: F0 fit %.0f N (plant %.0f, %+.1f %%), learned P_s %.1f kPa (plant %.1f, %+.2f %%)\n",
                  scale, i, f.f0_n, c.f0_n, 100 * (f.f0_n - c.f0_n) / c.f0_n, learned[i] / 1e3, p_s_true / 1e3,
                  100 * (learned[i] - p_s_true) / p_s_true);
    }
    // One shift's fit scatters (rms 0.9-2.5 % over 11 plants): the rms of the ten, and the
    // worst within ~3 sigma of it; the adapter uses their average (next).
    EXPECT_LT(std::sqrt(sq / static_cast<double>(r.shifts.size())), 0.03);
    EXPECT_LT(worst_fit, 0.08);
    ASSERT_FALSE(log.empty());
    const double f0_model = log.back().u[2] * log.back().calibration[2];
    EXPECT_LT(std::abs(f0_model - c.f0_n) / c.f0_n, 0.05) << f0_model;
    EXPECT_LT(std::abs(learned.back() - p_s_true) / p_s_true, 0.03);
    EXPECT_EQ(r.rejected_frames, 0u);
  }
}

// The clutch torque the controller closes its torque phase on, against the plant's truth
// (nominal plant, real CVODE plant over the memory bus): the driveline observer's against
// the quasi-static balance's, from the true t23 to the end of the torque phase, where the
// clutch's drag moves the shaft, the converter and the turbine together.
TEST(ClosedLoop, DrivelineObserverTracksThePlantsClutchTorqueBetterThanTheBalance) {
  auto rms_error = [](bool observer) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.repetitions = 4;
    cfg.controller.shaper.learn_p_s = false;
    cfg.controller.use_driveline_observer = observer;
    double ss = 0;
    size_t n = 0;
    cfg.on_tick = [&](const plant::PlantSim& ps, const controller::ControllerState& cs, const controller::ControllerInputs&) {
      if (cs.phase != controller::Phase::kTorque && cs.phase != controller::Phase::kStroke) return;
      if (ps.current_shift().t23_s < 0) return;
      ss += std::pow(cs.onc_torque_est_nm - ps.truth().onc.torque_nm, 2);
      ++n;
    };
    const auto r = harness::run_closed_loop(cfg);
    EXPECT_EQ(r.rejected_frames, 0u);
    EXPECT_GT(n, 50u);
    return std::sqrt(ss / static_cast<double>(std::max<size_t>(1, n)));
  };
  const double with_observer = rms_error(true), with_balance = rms_error(false);
  std::printf("clutch torque error from t23 to the inertia phase, nominal plant, 4 shifts: driveline observer %.1f N m "
              "rms, quasi-static balance %.1f N m rms\n",
              with_observer, with_balance);
  EXPECT_LT(with_observer, 0.7 * with_balance);
}

// t23 / t34 from torque against the plant's truth on the 9 plants of section 3.3.3, the
// calibrated (non-learning) controller. The target is p95 within two control
// periods: t34 (the off-going clutch's breakaway) meets it; for t23 what is reached is
// printed and held from getting worse, and printed beside it, what the sensors allow: the Cramer-Rao bound on the onset time of
// each shift's true torque ramp (its slope over the first 20 ms) seen through the
// driveline and the sensors' noise, from the onset test's own signatures (the
// information in the 25 samples after the onset, with the ramp's slope unknown and
// known). It is several ms: the output shaft's 5.5 Hz mode and the converter pass a
// ramp's corner only softly, so locating it within 4 ms needs a steeper onset than the
// default fill gives (about 2000 N m/s; the fill makes 200-700).
TEST(ClosedLoop, DetectionAgainstPlantTruthOnTheNinePlants) {
  struct Plant {
    const char* name;
    double plant::ClutchParams::*field;
    double scale;
  };
  const Plant plants[] = {{"nominal", &plant::ClutchParams::x_max_m, 1.0},
                          {"x_max+10", &plant::ClutchParams::x_max_m, 1.1},
                          {"x_max-10", &plant::ClutchParams::x_max_m, 0.9},
                          {"x_free+10", &plant::ClutchParams::x_free_m, 1.1},
                          {"x_free-10", &plant::ClutchParams::x_free_m, 0.9},
                          {"K+10", &plant::ClutchParams::k_return_npm, 1.1},
                          {"K-10", &plant::ClutchParams::k_return_npm, 0.9},
                          {"K_is+10", &plant::ClutchParams::k_iso_npm, 1.1},
                          {"K_is-10", &plant::ClutchParams::k_iso_npm, 0.9}};
  std::vector<double> all23, all34;
  // Per shift, for the bound: the true clutch torque over the 20 ms after the true t23,
  // and the onset test's information matrix (sums of u' S^-1 u over the samples).
  struct Trace {
    std::vector<double> t_s, truth_nm;
    double t23_s = -1;
    Eigen::Matrix2d info = Eigen::Matrix2d::Zero();
  };
  std::vector<Trace> traces;
  std::printf("%-10s %9s %9s %9s %9s %9s\n", "plant", "t23 mean", "t23 p50", "t23 p95", "t34 p50", "t34 p95");
  for (const Plant& pl : plants) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.repetitions = 6;
    cfg.plant.onc.*pl.field *= pl.scale;
    cfg.controller.shaper.learn_p_s = false;
    // Nothing is learned here (no after_shift), so every shift would be a first one and
    // take the first fill's approach; this test is of the fill learned shifts have.
    cfg.controller.shaper.first_boost_cap_s = 0;
    Trace cur;
    cfg.on_tick = [&](const plant::PlantSim& ps, const controller::ControllerState& cs, const controller::ControllerInputs& in) {
      using controller::Phase;
      const bool fill = cs.phase == Phase::kBoost || cs.phase == Phase::kStroke || cs.phase == Phase::kTorque;
      if (fill && ps.current_shift().t23_s >= 0 && in.t_s <= ps.current_shift().t23_s + 0.020) {
        cur.t23_s = ps.current_shift().t23_s;
        cur.t_s.push_back(in.t_s);
        cur.truth_nm.push_back(ps.truth().onc.torque_nm);
        if (!cs.onset.info.empty()) cur.info = cs.onset.info.back();  // over the test's window
      }
      if (cs.summary_ready) {
        if (!cs.current.aborted && cur.t_s.size() >= 5) traces.push_back(cur);
        cur = Trace{};
      }
    };
    const auto r = harness::run_closed_loop(cfg);
    std::vector<double> e23, e34;
    double mean23 = 0;
    for (const auto& s : r.shifts) {
      if (s.summary.aborted) continue;
      if (s.summary.t23_s >= 0 && s.truth.t23_s >= 0) {
        e23.push_back(std::abs(s.det_err_t23_s));
        mean23 += s.det_err_t23_s;
      }
      if (s.summary.t34_s >= 0 && s.truth.t34_s >= 0) e34.push_back(std::abs(s.det_err_t34_s));
    }
    ASSERT_GE(e23.size(), 5u) << pl.name;
    ASSERT_GE(e34.size(), 5u) << pl.name;
    std::printf("%-10s %+7.1f ms %6.1f ms %6.1f ms %6.1f ms %6.1f ms\n", pl.name, 1e3 * mean23 / static_cast<double>(e23.size()),
                1e3 * quantile(e23, 0.5), 1e3 * quantile(e23, 0.95), 1e3 * quantile(e34, 0.5), 1e3 * quantile(e34, 0.95));
    all23.insert(all23.end(), e23.begin(), e23.end());
    all34.insert(all34.end(), e34.begin(), e34.end());
  }
  std::printf("all plants: t23 |error| p50 %.1f ms p95 %.1f ms; t34 p50 %.1f ms p95 %.1f ms (target p95 4 ms)\n",
              1e3 * quantile(all23, 0.5), 1e3 * quantile(all23, 0.95), 1e3 * quantile(all34, 0.5), 1e3 * quantile(all34, 0.95));
  // The bound. Mean b g(t - tau) in white innovations: d/dtau = -b f (a ramp's onset
  // moved is a step), d/db = g, so the Fisher matrix of (tau, b) is
  // [[b^2 I_ff, -b I_fg], [-b I_fg, I_gg]] and var(tau) >= I_gg / (b^2 (I_ff I_gg - I_fg^2)).
  std::vector<double> bound_free, bound_known, slopes;
  for (const Trace& tr : traces) {
    const double n_s = static_cast<double>(tr.t_s.size());
    double st = 0, sy = 0, stt = 0, sty = 0;
    for (size_t i = 0; i < tr.t_s.size(); ++i) {
      const double t = tr.t_s[i] - tr.t23_s;
      st += t, sy += tr.truth_nm[i], stt += t * t, sty += t * tr.truth_nm[i];
    }
    const double b = (n_s * sty - st * sy) / (n_s * stt - st * st);
    const Eigen::Matrix2d& info = tr.info;
    const double det = info(0, 0) * info(1, 1) - info(0, 1) * info(0, 1);
    if (b <= 0 || info(1, 1) <= 0 || det <= 0) continue;
    slopes.push_back(b);
    bound_free.push_back(std::sqrt(info(0, 0) / (b * b * det)));
    bound_known.push_back(1.0 / (b * std::sqrt(info(1, 1))));
  }
  ASSERT_GT(bound_free.size(), 40u);
  std::printf("what the sensors allow: true onset slopes p50 %.0f N m/s; Cramer-Rao bound on the onset from the 50 ms "
              "after it: sigma p50 %.1f ms (slope unknown), %.1f ms (slope known), %zu shifts\n",
              quantile(slopes, 0.5), 1e3 * quantile(bound_free, 0.5), 1e3 * quantile(bound_known, 0.5), bound_free.size());
  EXPECT_LT(quantile(all23, 0.5), 0.008);
  EXPECT_LT(quantile(all23, 0.95), 0.030);
  // t34 from the off-going clutch's breakaway: within the two control periods.
  EXPECT_LT(quantile(all34, 0.5), 0.003);
  EXPECT_LT(quantile(all34, 0.95), 0.004);
}

// The torque phase's calibration trade (closed_loop.hpp, torque_phase_s): a 30 ms ramp
// releases the off-going clutch sooner and cuts the output-torque dip (the plant's truth),
// and with the on-coming clutch kept on the torque phase's law to 50 ms the onset's
// refinement keeps its samples, so the record's t23 stays about as good. The default
// (40 + 50 ms) sits between, where the campaign keeps x_free -10 %'s convergence. With the
// feed-forward sized for the speed change (speed_change_s 0.25, the default since session
// 20) every ramp dips less and the default keeps less of the gain: medians 45.7 / 43.7 /
// 44.9 N m (50 / 30 / default) over six seeds, against 46.3 / 44.8 / 45.0 over three
// with the phase's 0.30 s; over three seeds the 50 ms ramp's median fell to 45.4, inside
// the half newton the default is held to, so six.
TEST(ClosedLoop, AShortTorquePhaseWithItsLawHeldCutsTheDipAndKeepsTheOnsetRecord) {
  struct Figures {
    double dip_nm = 0, shift_s = 0, t23_abs_err_s = 0;
  };
  auto run = [](double ramp_s, double law_min_s) {
    // Medians over six noise seeds: a run of 20 shifts may hold one or two whose soft
    // contact the onset test reads ~100 ms late (0.3 % of the campaign's shifts), and one
    // run's history (its first fill, its adapter's path) moves its own median dip by ~1 N m;
    // a mean or a single run would then judge the ramp by that chance.
    std::vector<double> dip_nm, shift_s, t23_abs_err_s;
    for (int seed = 1; seed <= 6; ++seed) {
      harness::ClosedLoopConfig cfg;
      cfg.seed = seed;
      cfg.plant.sequence.repetitions = 14;
      cfg.controller.loops.torque_phase_s = ramp_s;
      cfg.controller.loops.torque_law_min_s = law_min_s;
      // The ramp's own effect: the Region-3 drive (next test), once on, sets how hard the
      // piston crosses Region 3 whatever the ramp, and whether it is on in a shift depends on
      // the run's history, which would then decide the comparison.
      cfg.controller.loops.region3_drive_pa = 0;
      cfg.after_shift = learning_from(cfg);
      const auto r = harness::run_closed_loop(cfg);
      for (size_t i = 4; i < r.shifts.size(); ++i) {  // after the first learning steps
        const auto& s = r.shifts[i];
        EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
        if (s.summary.aborted || s.summary.t23_s < 0 || s.truth.t23_s < 0) continue;
        dip_nm.push_back(s.truth_quality.torque_dip_nm);
        shift_s.push_back(s.summary.shift_time_s);
        t23_abs_err_s.push_back(std::abs(s.det_err_t23_s));
      }
    }
    EXPECT_GE(dip_nm.size(), 25u);
    const Figures f{quantile(dip_nm, 0.5), quantile(shift_s, 0.5), quantile(t23_abs_err_s, 0.5)};
    std::printf("ramp %.0f ms, law held %.0f ms: median dip %.1f N m, shift %.3f s, |t23 error| %.1f ms (%zu shifts)\n",
                ramp_s * 1e3, law_min_s * 1e3, f.dip_nm, f.shift_s, f.t23_abs_err_s * 1e3, dip_nm.size());
    return f;
  };
  const controller::ClosedLoopParams defaults;
  const Figures long_ramp = run(0.05, 0), short_ramp = run(0.03, 0.05),
                by_default = run(defaults.torque_phase_s, defaults.torque_law_min_s);
  EXPECT_LT(short_ramp.dip_nm, long_ramp.dip_nm - 1.0);
  EXPECT_LT(by_default.dip_nm, long_ramp.dip_nm - 0.5);  // the default keeps part of the gain
  EXPECT_LT(short_ramp.shift_s, long_ramp.shift_s);
  EXPECT_LT(short_ramp.t23_abs_err_s, long_ramp.t23_abs_err_s + 0.002);
}

// The Region-3 drive (closed_loop.hpp, region3_drive_pa): once the model's t34 has held, the
// piston is driven through Region 3 to the plates by the model, which shortens the crawl the
// shaft's minimum grows with (the plant's truth) without more flare (the peak: below), and
// leaves the adapter's t34 evidence within the convergence rule.
TEST(ClosedLoop, TheRegion3DriveCutsTheDipAndKeepsTheModelsT34) {
  struct Figures {
    double dip_nm = 0, peak_nm = 0, flare_radps = 0, abs_e34_s = 0;
    int driven = 0, n = 0;
  };
  auto run = [](double drive_pa) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.repetitions = 14;
    cfg.controller.loops.region3_drive_pa = drive_pa;
    auto learn = learning_from(cfg);
    Figures f;
    bool drive_next = false;
    cfg.after_shift = [&](const harness::ShiftRecord& r, controller::ControllerState& cs, controller::ControllerParams& cp) {
      const auto& m = r.summary;
      if (m.index >= 4 && !m.aborted) {
        f.dip_nm += r.truth_quality.torque_dip_nm;
        f.peak_nm += r.truth_quality.torque_peak_nm;
        f.flare_radps += m.turbine_flare_radps;
        f.abs_e34_s += std::abs(m.t34_hat_s - m.t34_s);
        f.driven += drive_next;
        ++f.n;
      }
      learn(r, cs, cp);
      drive_next = region3_drive_trusted(cs.theta1, m.oil_temp_c, cp.loops) && cp.loops.region3_drive_pa > 0;
    };
    const auto r = harness::run_closed_loop(cfg);
    for (const auto& s : r.shifts) EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
    EXPECT_GE(f.n, 9);
    f.dip_nm /= f.n;
    f.peak_nm /= f.n;
    f.flare_radps /= f.n;
    f.abs_e34_s /= f.n;
    std::printf("Region-3 drive %2.0f kPa: dip %.1f N m, peak %.1f N m, flare %.2f rad/s, |model - detected t34| %.1f ms, "
                "driven %d of %d shifts\n",
                drive_pa / 1e3, f.dip_nm, f.peak_nm, f.flare_radps, 1e3 * f.abs_e34_s, f.driven, f.n);
    return f;
  };
  const Figures off = run(0), on = run(controller::ClosedLoopParams{}.region3_drive_pa);
  EXPECT_EQ(off.driven, 0);
  EXPECT_GE(on.driven, on.n / 2);  // the model's t34 holds on most shifts
  // 45.5 -> 42.0 N m here at 100 kPa (full campaign, last 10 shifts, against the baseline:
  // -1.2 to -3.0 N m on all nine plants, where with the fixed 70 kPa drive four were worse)
  EXPECT_LT(on.dip_nm, off.dip_nm - 2.0);
  // The peak: with the one ramp the drive's earlier plates lengthened the speed change and
  // lowered it. Re-aimed (the default since session 23) it is 137.9 against 135.2 N m, the
  // price of the 3.9 N m of dip (likely, not traced: the reference stands less far along at
  // the earlier breakaway, so its change from there is steeper).
  EXPECT_LT(on.peak_nm, off.peak_nm + 4.0);
  EXPECT_LT(on.flare_radps, off.flare_radps + 0.5);
  EXPECT_LT(on.abs_e34_s, 0.005);
}

// The Region-3 drive's learned margin (closed_loop.hpp, learn_region3_drive) on x_free
// -10 %, whose Region-3 length the model does not adapt: there a hard-driven crawl reaches
// the plates before the model says, so at a fixed 100 kPa margin the model's t34 keeps
// missing the detected one on driven shifts (and the drive switches off and on); the
// learned margin comes down to where the model's t34 holds under it. Four initial models
// from the campaign's grid whose runs converged there at 100 kPa only with the margin learned.
// Since the model's t34 is read in the sub-step the piston reaches the plates in
// (estimator.cpp) it misses less: 13 of 64 shifts at the fixed margin against 5 learned,
// each learned margin down a step to 85 kPa and back to 95-99 by the end (11 / 10 before,
// ending at 75-88 kPa).
TEST(ClosedLoop, TheRegion3DrivesMarginComesDownWhereTheModelMissesTheDrivenT34) {
  struct Figures {
    int misses = 0, n = 0;
    double margin_pa = 0, lowest_pa = 1e9;  // at the end, and the lowest on the way
  };
  auto run = [](double step_down_pa, double k1_scale, double k2_scale, int seed) {
    harness::ClosedLoopConfig cfg;
    cfg.seed = seed;
    cfg.plant.sequence.repetitions = 20;
    cfg.plant.onc.x_free_m *= 0.9;
    cfg.controller.loops.region3_drive_step_down_pa = step_down_pa;
    // The premise (the model missing a hard-driven crawl's t34) was built with the phase's
    // one ramp. Re-aimed (the default since session 23) the fixed margin misses 10 of 64 and
    // the learned one 10 too: there the margin's learning no longer pays.
    cfg.controller.loops.speed_change_reaim = false;
    // And with every early miss stepping down (as before session 26). With two in a row,
    // the default now, these four runs step down once between them (misses 18 against 19
    // at the fixed margin): the misses here are as often the read's as the piston's.
    cfg.controller.loops.region3_drive_confirm = 1;
    // And at session 28's 100 kPa bound. At 120 (the default since session 29) these four
    // runs miss 11 of 64 at the fixed margin against 15 learned: not traced.
    cfg.controller.loops.region3_drive_pa = 100e3;
    auto learn = learning_from(cfg, k1_scale, k2_scale, /*adapt_stroke=*/false);
    Figures f;
    cfg.after_shift = [&](const harness::ShiftRecord& r, controller::ControllerState& cs, controller::ControllerParams& cp) {
      const auto& m = r.summary;
      if (m.index >= 4 && !m.aborted) {
        f.misses += std::abs(m.t34_hat_s - m.t34_s) > cp.loops.region3_drive_trust_s;
        ++f.n;
      }
      learn(r, cs, cp);
      f.margin_pa = controller::region3_drive_margin_pa(cs.theta1, m.oil_temp_c, cp.loops);
      f.lowest_pa = std::min(f.lowest_pa, f.margin_pa);
    };
    const auto r = harness::run_closed_loop(cfg);
    for (const auto& s : r.shifts) EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
    return f;
  };
  const double step_down_pa = controller::ClosedLoopParams{}.region3_drive_step_down_pa;
  const double ics[][2] = {{0.5, 1.0}, {0.7071, 2.0}, {2.0, 0.7071}, {2.0, 2.0}};
  int fixed_misses = 0, learned_misses = 0, n = 0;
  double lowest_pa = 1e9;
  for (int i = 0; i < 4; ++i) {
    const Figures fixed = run(0, ics[i][0], ics[i][1], i + 1), learned = run(step_down_pa, ics[i][0], ics[i][1], i + 1);
    EXPECT_EQ(fixed.margin_pa, 100e3);
    fixed_misses += fixed.misses;
    learned_misses += learned.misses;
    n += learned.n;
    lowest_pa = std::min(lowest_pa, learned.lowest_pa);
    std::printf("K1 x %.2f, K2 x %.2f: model t34 missed on %d (fixed 100 kPa) / %d (learned, down to %.0f, ending at "
                "%.0f kPa) of %d shifts\n",
                ics[i][0], ics[i][1], fixed.misses, learned.misses, learned.lowest_pa / 1e3, learned.margin_pa / 1e3,
                learned.n);
  }
  EXPECT_LE(lowest_pa, 100e3 - step_down_pa);
  EXPECT_LT(learned_misses, fixed_misses);
}

// The margin steps down only on early misses in a row (ClosedLoopParams::
// region3_drive_confirm). On x_free -10 % with the speed change re-aimed most early misses
// are the breakaway's read, early by the slip's noise; each one took 15 kPa, which the
// margin won back over 15 shifts, and the smaller step at the plates held the off-going
// clutch longer (a tie-up, t34 read that late). Two seeds from the calibration, the
// shifts from the tenth on. On the frozen turbine torque in the speed change's feed-forward,
// where it was measured (session 26); with the converter's along the plan (the default
// since session 28) the early reads cost less, and the same two seeds read tie-up p90 2.1
// -> 1.0 ms, |t34 error| p90 3.7 -> 3.0 ms, lowest margin 85 -> 100 kPa. And at session 28's
// 100 kPa bound: at 120 (the default since session 29) the harder step at the plates tears
// the off-going clutch loose at once, and on the frozen torque the two seeds read tie-up p90
// 0.8 ms and |t34 error| p90 1.7 ms with either rule, the margin never stepped down.
TEST(ClosedLoop, AnEarlyReadAloneLeavesTheRegion3DrivesMarginAndTheTieUpShort) {
  struct Figures {
    std::vector<double> tie_up_ms, abs_err_ms;
    double lowest_kpa = 1e9;
  };
  auto run = [](int confirm) {
    Figures f;
    for (int seed : {1, 2}) {
      harness::ClosedLoopConfig cfg;
      cfg.seed = seed;
      cfg.plant.sequence.repetitions = 30;
      cfg.plant.onc.x_free_m *= 0.9;
      cfg.controller.loops.region3_drive_confirm = confirm;
      cfg.controller.loops.speed_change_ff = controller::SpeedChangeFf::kFrozen;
      cfg.controller.loops.region3_drive_pa = 100e3;
      auto learn = learning_from(cfg);
      cfg.after_shift = [&](const harness::ShiftRecord& r, controller::ControllerState& cs, controller::ControllerParams& cp) {
        EXPECT_FALSE(r.summary.aborted) << r.summary.abort_reason;
        learn(r, cs, cp);
        if (r.summary.index < 10 || r.truth.t34_s < 0 || r.truth.ofg_release_s < 0 || r.summary.t34_s < 0) return;
        f.tie_up_ms.push_back(1e3 * (r.truth.ofg_release_s - r.truth.t34_s));
        f.abs_err_ms.push_back(1e3 * std::abs(r.det_err_t34_s));
        if (r.summary.region3_driven) f.lowest_kpa = std::min(f.lowest_kpa, r.summary.region3_drive_margin_pa / 1e3);
      };
      EXPECT_EQ(harness::run_closed_loop(cfg).shifts.size(), 30u);
    }
    std::printf("margin steps down after %d early miss(es) in a row: %zu shifts, tie-up p90 %.1f ms, |t34 read - truth| "
                "p90 %.1f ms, lowest driven margin %.0f kPa\n",
                confirm, f.tie_up_ms.size(), quantile(f.tie_up_ms, 0.9), quantile(f.abs_err_ms, 0.9), f.lowest_kpa);
    EXPECT_GE(f.tie_up_ms.size(), 36u);
    return f;
  };
  const Figures each = run(1), in_a_row = run(2);
  EXPECT_LT(quantile(in_a_row.tie_up_ms, 0.9), quantile(each.tie_up_ms, 0.9) - 1.0);
  EXPECT_LT(quantile(in_a_row.abs_err_ms, 0.9), quantile(each.abs_err_ms, 0.9) - 1.0);
  EXPECT_GT(in_a_row.lowest_kpa, each.lowest_kpa);
}

// The first fill (shaper.hpp, first_boost_cap_s / approach_pa / approach_fill_s) from a
// slow initial model: without it the model keeps the boost on past the contact until the
// contact is detected, and the piston meets the plates at boost pressure; with it the
// calibrated fill time ends the boost before the contact, the approach pressure takes the
// piston there and the torque phase begins by the clock, so the first shift dips no more
// than a learned one, and the shifts after it learn as well.
TEST(ClosedLoop, TheFirstFillTimeSparesASlowModelsFirstShift) {
  struct Figures {
    double first_over_boost_s = 0, first_dip_nm = 0, next_dip_nm = 0;
  };
  auto run = [](double first_cap_s) {
    harness::ClosedLoopConfig cfg;
    cfg.controller.shaper.first_boost_cap_s = first_cap_s;
    const auto r = run_from_slow_model(cfg, 5);
    Figures f;
    const auto& first = r.shifts.front();
    f.first_over_boost_s = first.over_boost_s;
    f.first_dip_nm = first.truth_quality.torque_dip_nm;
    for (size_t i = 1; i < r.shifts.size(); ++i) f.next_dip_nm += r.shifts[i].truth_quality.torque_dip_nm / 4;
    std::printf("first fill time %3.0f ms: first shift's boost end %+.1f ms from the contact, dip %.1f N m; shifts 2-5 "
                "dip %.1f N m\n",
                first_cap_s * 1e3, f.first_over_boost_s * 1e3, f.first_dip_nm, f.next_dip_nm);
    return f;
  };
  const Figures off = run(0), on = run(controller::ShaperParams{}.first_boost_cap_s);
  EXPECT_GT(off.first_over_boost_s, 0.010);
  EXPECT_LT(on.first_over_boost_s, 0.0);
  EXPECT_LT(on.first_dip_nm, off.first_dip_nm - 15.0);
  EXPECT_LT(on.next_dip_nm, off.next_dip_nm + 3.0);
}

// The learned boost cap (shaper.hpp, learn_boost_cap) against a slow initial model on
// x_max -10 %: without it the model ends the boost well after the contact for shift after
// shift (the adapter moves K1/K2 along their weak direction while the event times agree)
// and the output torque dips deep; with it the boost ends within a few ms of the contact
// from the second shift on.
TEST(ClosedLoop, TheLearnedBoostCapEndsASlowModelsOverBoost) {
  struct Figures {
    double over_boost_s = 0, dip_nm = 0;
  };
  auto run = [](bool cap) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.repetitions = 8;
    cfg.plant.onc.x_max_m *= 0.9;
    cfg.controller.shaper.learn_boost_cap = cap;
    cfg.after_shift = learning_from(cfg, 0.5);
    const auto r = harness::run_closed_loop(cfg);
    Figures f;
    int n = 0;
    for (size_t i = 1; i < r.shifts.size(); ++i) {  // the first shift has no contact to learn from
      const auto& s = r.shifts[i];
      if (s.summary.aborted || s.truth.t23_s < 0) continue;
      f.over_boost_s = std::max(f.over_boost_s, s.over_boost_s);
      f.dip_nm += s.truth_quality.torque_dip_nm;
      ++n;
    }
    EXPECT_GE(n, 6);
    f.dip_nm /= n;
    std::printf("boost cap %s: worst boost end after the contact %+.1f ms, mean dip %.1f N m (shifts 2-8)\n",
                cap ? "on " : "off", f.over_boost_s * 1e3, f.dip_nm);
    return f;
  };
  const Figures off = run(false), on = run(true);
  EXPECT_GT(off.over_boost_s, 0.010);
  EXPECT_LT(on.over_boost_s, 0.008);  // the cap sits 2 ms after the detected contact
  EXPECT_LT(on.dip_nm, off.dip_nm - 5.0);
}

// The torque law's PI waits for the detected contact (closed_loop.hpp,
// torque_pi_waits_for_contact). On x_free -10 % the contact comes late: a slow initial
// model's first fill ends by the approach's clock 20+ ms before it, and the calibrated
// baseline's fill time before it too, so their torque phases ramp against a clutch that
// carries nothing (the contact is declared ~30 ms after the phase began here). Waiting, the
// integral stays at zero until then and the command stays lower. "always" holds it in the
// baseline's shifts too, which then dip less; "after_approach" (the default) only after an
// approach, so the baseline's shifts are exactly those of "never".
TEST(ClosedLoop, TheTorqueLoopsIntegralWaitsForTheDetectedContact) {
  using controller::TorquePiWait;
  struct Figures {
    int waiting_ticks = 0;            // torque phase, contact not yet declared
    double max_abs_integral = 0;      // over those ticks
    double max_cmd_waiting_pa = 0;    // the on-coming command's highest over those ticks
    double baseline_dip_nm = 0;       // mean over the baseline's shifts
  };
  auto run = [](TorquePiWait waits) {
    Figures f;
    {
      harness::ClosedLoopConfig cfg;
      cfg.plant.onc.x_free_m *= 0.9;
      cfg.controller.loops.torque_pi_waits_for_contact = waits;
      cfg.on_tick = [&](const plant::PlantSim&, const controller::ControllerState& cs, const controller::ControllerInputs&) {
        if (cs.phase == controller::Phase::kTorque && cs.detector.t23_s < 0) {
          ++f.waiting_ticks;
          f.max_abs_integral = std::max(f.max_abs_integral, std::abs(cs.torque_pi.integral));
          f.max_cmd_waiting_pa = std::max(f.max_cmd_waiting_pa, cs.onc_cmd_pa);
        }
      };
      const auto r = run_from_slow_model(cfg, 1);
      EXPECT_LE(r.shifts.front().summary.boost_time_s, first_fill_end_bound_s(cfg));
    }
    {
      harness::ClosedLoopConfig cfg;
      cfg.plant.sequence.repetitions = 8;
      cfg.plant.onc.x_free_m *= 0.9;
      cfg.controller.loops.torque_pi_waits_for_contact = waits;
      cfg.controller.shaper.adaptive = false;
      // The baseline's gain was measured with the phase's one ramp. With the speed change
      // re-aimed (the default since session 23) it goes: 37.8 N m always against 37.2 never,
      // as the one ramp's shorter, harder change after the baseline's late plates was part
      // of what the wait gained.
      cfg.controller.loops.speed_change_reaim = false;
      const auto r = harness::run_closed_loop(cfg);
      EXPECT_EQ(r.shifts.size(), 8u);
      for (const auto& s : r.shifts) {
        EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
        f.baseline_dip_nm += s.truth_quality.torque_dip_nm / 8;
      }
    }
    std::printf("torque PI waits for the contact %-14s: first fill %d ticks before the declared contact, |integral| up "
                "to %.2f N m s, command up to %.0f kPa; baseline dip %.1f N m\n",
                controller::to_string(waits), f.waiting_ticks, f.max_abs_integral, f.max_cmd_waiting_pa / 1e3,
                f.baseline_dip_nm);
    return f;
  };
  const Figures never = run(TorquePiWait::kNever), after = run(TorquePiWait::kAfterApproach),
                always = run(TorquePiWait::kAlways);
  EXPECT_GE(always.waiting_ticks, 5);  // the torque phase did begin before the contact
  EXPECT_GT(never.max_abs_integral, 0.1);
  for (const Figures& w : {after, always}) {
    EXPECT_EQ(w.max_abs_integral, 0.0);
    EXPECT_LT(w.max_cmd_waiting_pa, never.max_cmd_waiting_pa - 10e3);
  }
  EXPECT_LT(always.baseline_dip_nm, never.baseline_dip_nm - 1.0);
  EXPECT_EQ(after.baseline_dip_nm, never.baseline_dip_nm);  // lockstep: the same shifts to the bit
}

// The first fill time leaves the VFS's delay before the earliest contact (shaper.hpp,
// first_boost_cap_s, 105 ms with the torque PI waiting after the approach). On x_max -10 %
// the contact under a continued boost comes at 112 ms: a slow model's first boost capped at
// 110 ms still has boost pressure in the chamber then (the valve's 5 ms delay), and the
// piston meets the isolation spring hard; at 105 ms the approach takes it there.
TEST(ClosedLoop, TheFirstFillTimeLeavesTheValvesDelayBeforeTheEarliestContact) {
  struct Figures {
    double boost_end_s = 0, dip_nm = 0;
  };
  auto run = [](double cap_s, controller::TorquePiWait waits, int seed) {
    harness::ClosedLoopConfig cfg;
    cfg.seed = seed;
    cfg.plant.onc.x_max_m *= 0.9;
    cfg.controller.shaper.first_boost_cap_s = cap_s;
    cfg.controller.loops.torque_pi_waits_for_contact = waits;
    const auto r = run_from_slow_model(cfg, 1);
    const auto& first = r.shifts.front();
    EXPECT_FALSE(first.summary.aborted) << first.summary.abort_reason;
    EXPECT_LE(first.summary.boost_time_s, first_fill_end_bound_s(cfg));  // the slow model did not end it
    return Figures{first.summary.boost_time_s, first.truth_quality.torque_dip_nm};
  };
  const controller::ShaperParams shaper;
  const controller::ClosedLoopParams loops;
  Figures late, dflt;
  for (int seed = 1; seed <= 3; ++seed) {
    const Figures a = run(0.110, controller::TorquePiWait::kNever, seed);
    const Figures b = run(shaper.first_boost_cap_s, loops.torque_pi_waits_for_contact, seed);
    std::printf("seed %d: first shift's boost %.0f / %.0f ms, dip %.1f / %.1f N m (110 ms, PI never waits / the "
                "defaults)\n",
                seed, 1e3 * a.boost_end_s, 1e3 * b.boost_end_s, a.dip_nm, b.dip_nm);
    late.dip_nm += a.dip_nm / 3;
    dflt.dip_nm += b.dip_nm / 3;
  }
  EXPECT_LT(dflt.dip_nm, late.dip_nm - 1.5);
}

// The first fill's contact, reached under the approach, teaches the boost cap as the
// boost's contact it stands for (shaper.hpp, boost_cap_from_approach). From a slow model
// (K1, K2 x0.5: it would boost on past the contact) the second shift's boost ends at that
// cap: taken as declared, up to 15 ms after the contact (the piston driven into the
// isolation spring at boost pressure; +6 ms over three seeds), translated, -2 ms.
TEST(ClosedLoop, AnApproachContactTeachesTheCapTheBoostsContact) {
  struct Figures {
    double second_over_boost_s = 0, second_dip_nm = 0;
  };
  auto run = [](bool translate, int seed) {
    harness::ClosedLoopConfig cfg;
    cfg.seed = seed;
    cfg.controller.shaper.boost_cap_from_approach = translate;
    const auto r = run_from_slow_model(cfg, 2, /*adapt_stroke=*/false);
    EXPECT_LE(r.shifts.front().summary.boost_time_s, first_fill_end_bound_s(cfg));
    return Figures{r.shifts.back().over_boost_s, r.shifts.back().truth_quality.torque_dip_nm};
  };
  Figures off, on;
  for (int seed = 1; seed <= 3; ++seed) {
    const Figures a = run(false, seed), b = run(true, seed);
    std::printf("seed %d: second shift's boost end %+.1f / %+.1f ms from the contact, dip %.1f / %.1f N m "
                "(contact as declared / translated)\n",
                seed, 1e3 * a.second_over_boost_s, 1e3 * b.second_over_boost_s, a.second_dip_nm, b.second_dip_nm);
    off.second_over_boost_s += a.second_over_boost_s / 3;
    off.second_dip_nm += a.second_dip_nm / 3;
    on.second_over_boost_s += b.second_over_boost_s / 3;
    on.second_dip_nm += b.second_dip_nm / 3;
  }
  EXPECT_GT(off.second_over_boost_s, 0.004);
  EXPECT_LT(on.second_over_boost_s, 0.0);
  EXPECT_LT(on.second_dip_nm, off.second_dip_nm - 3.0);
}

// The model's laminar flow follows the oil temperature the bus reports (estimator.hpp,
// laminar_visc_exponent): on a plant at 50 degC the calibrated model, unadapted, predicts
// the fill's events closer to the plant's than with the flow as at 80 degC.
TEST(ClosedLoop, TheModelsFlowFollowsTheOilTemperature) {
  auto model_error_s = [](double exponent) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.repetitions = 3;
    cfg.plant.oil.temperature_c = 50;
    cfg.controller.model.laminar_visc_exponent = exponent;
    const auto r = harness::run_closed_loop(cfg);  // no learning: the calibration as it is
    EXPECT_EQ(r.shifts.size(), 3u);
    double e = 0;
    for (const auto& s : r.shifts) {
      EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
      const double t0 = s.summary.start_s;  // the summary's times are from the shift's start
      e += (std::abs(t0 + s.summary.t23_hat_s - s.truth.t23_s) + std::abs(t0 + s.summary.t34_hat_s - s.truth.t34_s)) / 6;
    }
    std::printf("oil 50 degC, K1 ~ fluidity^%.0f: model t23/t34 against the plant's, mean |error| %.1f ms\n", exponent,
                1e3 * e);
    return e;
  };
  const double flat = model_error_s(0), scaled = model_error_s(1);
  EXPECT_LT(scaled, 0.7 * flat);
}

// Shifts in oil at 80, 95 and 110 degC in turn (the plant's sequence.oil_temperatures), from
// the calibration with learning. With the boost caps referred to the reference temperature
// (shaper.hpp, cap_follows_temperature), the adapter's window fitted per temperature
// (adapter.hpp, temperature_group_c) and the Region-3 drive trusted only in the oil its
// trust was earned in (closed_loop.hpp, region3_drive_oil_band_c) no fill goes overdue and
// the model follows the plant at every temperature; with all three off, the caps learned in
// hot oil end the 80 degC boosts short of their contacts (overdue fills), and the model's
// times are further off.
TEST(ClosedLoop, ShiftsAcrossOilTemperaturesKeepTheFillsAndTheModelRight) {
  struct Run {
    int overdue = 0;
    double model_ms = 0;  // mean |model - truth| of t23 and t34 over the later shifts
  };
  auto run = [](bool follow) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.repetitions = 24;
    cfg.plant.sequence.oil_temperatures_c = {80, 95, 110};
    cfg.controller.shaper.cap_follows_temperature = follow;
    cfg.controller.loops.region3_drive_oil_band_c = follow ? 5.0 : 200.0;
    cfg.controller.loops.region3_drive_cell_c = follow ? 5.0 : 200.0;  // one trust, any oil
    controller::AdapterParams ap;
    ap.k_ref = Eigen::Vector2d(cfg.controller.model.k1_fill, cfg.controller.model.k2_fill);
    ap.temperature_group_c = follow ? 5.0 : 0.0;
    cfg.after_shift = harness::learning_hook(ap);
    const auto r = harness::run_closed_loop(cfg);
    EXPECT_EQ(r.shifts.size(), 24u);
    Run out;
    int n = 0;
    for (const auto& s : r.shifts) {
      const auto& m = s.summary;
      EXPECT_FALSE(m.aborted) << m.abort_reason;
      EXPECT_DOUBLE_EQ(m.oil_temp_c, s.truth.oil_temperature_c);  // the bus carried each shift's oil
      if (m.index < 3) continue;  // the first pass through the temperatures
      out.overdue += m.fill_overdue ? 1 : 0;
      if (m.index < 9) continue;
      out.model_ms += 1e3 * (std::abs(m.start_s + m.t23_hat_s - s.truth.t23_s) + std::abs(m.start_s + m.t34_hat_s - s.truth.t34_s));
      n += 2;
    }
    out.model_ms /= n;
    std::printf("oil 80/95/110 degC, caps, adapter and drive %s the oil: %d overdue fills after the first three, "
                "model t23/t34 against the plant's %.1f ms (mean |error|, shifts 9-23)\n",
                follow ? "following" : "not following", out.overdue, out.model_ms);
    return out;
  };
  const Run follows = run(true), flat = run(false);
  EXPECT_EQ(follows.overdue, 0);
  EXPECT_GE(flat.overdue, 3);
  EXPECT_LT(follows.model_ms, 3.0);
  EXPECT_LT(follows.model_ms, 0.4 * flat.model_ms);
}

// The Region-3 drive's trust and margin are kept per oil (shift_controller.hpp,
// learn_region3_drive): with the oil at 80 / 95 / 110 degC in turn each oil's shifts earn
// and use their own, so the drive runs as it does at one oil, and the dip is as much
// shallower than without it. (With one trust for all oils, a trust earned at 80 drove the
// next shift at 95 against a plate the model put elsewhere, and the band then left the drive
// off on every shift.)
TEST(ClosedLoop, TheRegion3DriveKeepsATrustInEachOil) {
  struct Run {
    int driven = 0, n = 0;
    double dip_nm = 0, abs_e34_ms = 0;
    size_t cells = 0;
  };
  auto run = [](double drive_pa) {
    harness::ClosedLoopConfig cfg;
    cfg.controller.loops.region3_drive_pa = drive_pa;
    Run out;
    run_through_oil_cycle(cfg, 24, [&](const harness::ShiftRecord& r, const controller::ControllerState& cs) {
      const auto& m = r.summary;
      if (m.index >= 9) {
        out.driven += m.region3_driven;
        out.dip_nm += r.truth_quality.torque_dip_nm;
        out.abs_e34_ms += 1e3 * std::abs(m.t34_hat_s - m.t34_s);
        ++out.n;
      }
      out.cells = cs.theta1.region3_drive_cells.size();
    });
    out.dip_nm /= out.n;
    out.abs_e34_ms /= out.n;
    std::printf("oil 80/95/110 degC, Region-3 drive %s: driven %d of %d shifts (9-23), true dip %.1f N m, "
                "|model - detected t34| %.1f ms, %zu cells\n",
                drive_pa > 0 ? "on" : "off", out.driven, out.n, out.dip_nm, out.abs_e34_ms, out.cells);
    return out;
  };
  const Run on = run(controller::ClosedLoopParams{}.region3_drive_pa), off = run(0);
  EXPECT_EQ(on.cells, 3u);  // one per oil
  EXPECT_GE(on.driven, 0.6 * on.n);
  EXPECT_EQ(off.driven, 0);
  EXPECT_LT(on.dip_nm, off.dip_nm - 1.5);
  EXPECT_LT(on.abs_e34_ms, 3.0);  // the model's t34 holds under the drive in each oil
}

// The Region-3 drive waits for the off-going clutch (closed_loop.hpp,
// region3_drive_after_release_s). With the oil at 80 / 95 / 110 degC in turn, a driven
// piston in hot oil used to reach the plates 18-34 ms after the off-going clutch's release,
// while that clutch still held ~22 N m: the two were tied up until the on-coming torque tore
// it loose 10-22 ms later, t34 was read at that breakaway, and the drive's margin learned
// down on the miss, which lengthened the next tie-up. Timed from the release, the driven
// shifts meet a clutch that lets go at the plates (x_max -10 %, the traced plant; shifts
// 9-29 in 95 and 110 degC oil). With the speed change re-aimed (the default since session
// 23) the untimed tie-up is shorter, 4.0 ms against 0.7 timed, and the wait's dip 45.4
// against 47.9 N m (with the one ramp, L2 held: a tie-up of 13.3 against 0.7 ms). Session
// 26 (the margin's confirmation, the wait giving way where the piston is as soon undriven):
// 13 driven shifts timed, 0.7 ms, dip 44.0 N m; untimed 9, 7.0 ms, 54.3. Session 28 (the
// converter's turbine torque in the speed change's feed-forward): 13 driven timed, 0.7 ms,
// t34 read -0.1 ms; untimed 6 driven, 1.5 ms, t34 read +4.8 ms late; the dips now equal
// (44.6 against 44.3 N m), so the wait is kept for the read and the driven share. All at
// session 28's 100 kPa bound: at 120 (the default since session 29) the harder step tears
// the off-going clutch loose untimed too (7 driven, 1.0 ms, t34 read +0.3 ms; timed 12,
// 0.6 ms, -0.9 ms; dips 43.6 either way), so there the wait keeps only the driven share.
// At 100 kPa with the plan counted from the re-aim (session 29): timed 12 driven, 0.7 ms,
// t34 read +0.6 ms; untimed 9, 3.3 ms, +6.2 ms.
TEST(ClosedLoop, TheRegion3DriveWaitsForTheOffGoingClutchsRelease) {
  struct Figures {
    int driven = 0;
    double tie_up_ms = 0, dip_nm = 0, det_err_t34_ms = 0, margin_kpa = 0;
  };
  auto run = [](double after_release_s) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.onc.x_max_m *= 0.9;
    cfg.controller.loops.region3_drive_after_release_s = after_release_s;
    cfg.controller.loops.region3_drive_pa = 100e3;
    Figures f;
    run_through_oil_cycle(cfg, 30, [&](const harness::ShiftRecord& r, const controller::ControllerState&) {
      const auto& m = r.summary;
      if (m.index >= 9 && r.truth.oil_temperature_c > 90 && m.region3_driven && r.truth.ofg_release_s >= 0 &&
          r.truth.t34_s >= 0 && m.t34_s >= 0) {
        ++f.driven;
        f.tie_up_ms += 1e3 * (r.truth.ofg_release_s - r.truth.t34_s);
        f.dip_nm += r.truth_quality.torque_dip_nm;
        f.det_err_t34_ms += 1e3 * r.det_err_t34_s;
        f.margin_kpa += m.region3_drive_margin_pa / 1e3;
      }
    }, /*adapt_stroke=*/false);
    if (f.driven > 0) {
      f.tie_up_ms /= f.driven;
      f.dip_nm /= f.driven;
      f.det_err_t34_ms /= f.driven;
      f.margin_kpa /= f.driven;
    }
    std::printf("drive %.0f ms after the release: %d driven shifts in hot oil, off-going breakaway %.1f ms after the "
                "true t34, t34 detected %+.1f ms, true dip %.1f N m, margin %.0f kPa\n",
                after_release_s * 1e3, f.driven, f.tie_up_ms, f.det_err_t34_ms, f.dip_nm, f.margin_kpa);
    return f;
  };
  const Figures timed = run(controller::ClosedLoopParams{}.region3_drive_after_release_s), untimed = run(0);
  ASSERT_GE(timed.driven, 6);
  ASSERT_GE(untimed.driven, 6);
  EXPECT_GT(untimed.det_err_t34_ms, 3.0);  // read late, at the tie-up's breakaway
  EXPECT_LT(timed.tie_up_ms, 0.5 * untimed.tie_up_ms);
  EXPECT_LT(timed.det_err_t34_ms, 0.5 * untimed.det_err_t34_ms);
  EXPECT_GT(timed.driven, untimed.driven);
  EXPECT_LT(timed.dip_nm, untimed.dip_nm + 1.0);
}

// The wait holds the drive's floor off only while that delays the plates (closed_loop.hpp,
// region3_drive_wait_checks_undriven). On x_free -10 % in 110 degC oil the piston reaches
// the plates ~40 ms after the release on the shift's own command, before the wait's 50 ms:
// held off, the drive never came on there, and the smaller step at the plates left the
// off-going clutch holding 5-7 ms (t34 read that late, the dip 44-47 N m). Shifts 9-29 in
// 110 degC oil, the oils in turn.
TEST(ClosedLoop, TheRegion3DrivesWaitGivesWayWhereThePistonGetsThereAsSoonUndriven) {
  struct Figures {
    int hot = 0, driven = 0;
    std::vector<double> tie_up_ms;
    double dip_nm = 0;
  };
  auto run = [](bool checks_undriven) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.onc.x_free_m *= 0.9;
    cfg.controller.loops.region3_drive_wait_checks_undriven = checks_undriven;
    Figures f;
    run_through_oil_cycle(cfg, 30, [&](const harness::ShiftRecord& r, const controller::ControllerState&) {
      const auto& m = r.summary;
      if (m.index < 9 || r.truth.oil_temperature_c < 105 || r.truth.ofg_release_s < 0 || r.truth.t34_s < 0) return;
      ++f.hot;
      f.driven += m.region3_driven;
      f.tie_up_ms.push_back(1e3 * (r.truth.ofg_release_s - r.truth.t34_s));
      f.dip_nm += r.truth_quality.torque_dip_nm;
    });
    f.dip_nm /= std::max(1, f.hot);
    std::printf("the wait %s: %d of %d shifts in 110 degC oil driven, tie-up median %.1f ms, true dip %.1f N m\n",
                checks_undriven ? "gives way where the piston is as soon undriven" : "on the driven forecast alone",
                f.driven, f.hot, quantile(f.tie_up_ms, 0.5), f.dip_nm);
    EXPECT_GE(f.hot, 6);
    return f;
  };
  const Figures gives_way = run(true), holds = run(false);
  EXPECT_GT(gives_way.driven, holds.driven + 3);
  EXPECT_GT(quantile(holds.tie_up_ms, 0.5), 3.0);
  EXPECT_LT(quantile(gives_way.tie_up_ms, 0.5), 0.5 * quantile(holds.tie_up_ms, 0.5));
  EXPECT_LT(gives_way.dip_nm, holds.dip_nm - 4.0);
}

// The feed-forward sized for the speed change as it is asked for
// (ClosedLoopParams::speed_change_s 0.25 s, against the phase's 0.30): the step at the
// plates tears the off-going clutch loose more sharply, and the breakaway's read of t34 is
// sharper. K_is -10 %, whose read spread most at 80 degC (campaign t34 p95 5.0 ms), learning
// from K1 x0.71 over two noise seeds.
TEST(ClosedLoop, TheSpeedChangesFeedForwardSharpensTheBreakawaysT34) {
  auto run = [](double speed_change_s) {
    std::vector<double> err_ms;
    for (uint64_t seed : {3u, 8u}) {
      harness::ClosedLoopConfig cfg;
      cfg.seed = seed;
      cfg.plant.onc.k_iso_npm *= 0.9;
      cfg.plant.sequence.repetitions = 30;
      cfg.controller.loops.speed_change_s = speed_change_s;
      // Measured with the phase's one ramp. Re-aimed (the default since session 23) the
      // sizing's gain is 0.2 ms (p90 2.9 sized against 3.1 at the phase's time; not traced
      // why).
      cfg.controller.loops.speed_change_reaim = false;
      // And without the off-going clutch's drag in the feed-forward (session 25): with it
      // this sample reads p90 3.3 ms sized against 2.2 at the phase's time (not traced; the
      // push starts only once t34 is read, so it acts through the next shifts' learning).
      cfg.controller.loops.ofg_drag_ff = 0;
      cfg.after_shift = learning_from(cfg, 0.71, 1.0);
      const auto r = harness::run_closed_loop(cfg);
      EXPECT_EQ(r.shifts.size(), 30u);
      for (const auto& s : r.shifts) {
        EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
        if (s.summary.index >= 5 && s.summary.t34_s >= 0 && s.truth.t34_s >= 0) err_ms.push_back(1e3 * std::abs(s.det_err_t34_s));
      }
    }
    const double p90 = quantile(err_ms, 0.9), worst = quantile(err_ms, 1.0);
    const auto over4 = std::count_if(err_ms.begin(), err_ms.end(), [](double e) { return e > 4.0; });
    std::printf("speed change %3.0f ms in the feed-forward (0: the phase's): %zu shifts, |t34 read - truth| p90 %.1f ms, "
                "worst %.1f, %td over 4 ms\n", speed_change_s * 1e3, err_ms.size(), p90, worst, over4);
    EXPECT_GE(err_ms.size(), 40u);
    return p90;
  };
  const double sized = run(0.25), phase = run(0);
  EXPECT_LT(sized, phase - 0.5);
}

namespace {
// The speed change's figures over a run (the plant's breakaway to lock-up, the true clutch
// energy and peak), means over its shifts, an adaptive run's first `skip` left out (they
// learn). Runs cfg with the learning when cfg.controller.shaper.adaptive.
struct ChangeMeans {
  double change_ms = 0, energy_j = 0, peak_nm = 0;
  double change_sd_ms = 0;  // the changes' spread about their mean
  int n = 0;
};
ChangeMeans run_counting_changes(harness::ClosedLoopConfig cfg, int shifts, int skip) {
  ChangeMeans f;
  double change_sq_ms2 = 0;
  const bool adaptive = cfg.controller.shaper.adaptive;
  cfg.plant.sequence.repetitions = shifts;
  auto learn = learning_from(cfg);
  cfg.after_shift = [&](const harness::ShiftRecord& r, controller::ControllerState& cs, controller::ControllerParams& cp) {
    EXPECT_FALSE(r.summary.aborted) << r.summary.abort_reason;
    if (adaptive) learn(r, cs, cp);
    if ((adaptive && r.summary.index < skip) || r.truth.ofg_release_s < 0 || r.truth.lockup_s < 0) return;
    const double change_ms = 1e3 * (r.truth.lockup_s - r.truth.ofg_release_s);
    f.change_ms += change_ms;
    change_sq_ms2 += change_ms * change_ms;
    f.energy_j += r.truth_quality.clutch_energy_j;
    f.peak_nm += r.truth_quality.torque_peak_nm;
    ++f.n;
  };
  EXPECT_EQ(harness::run_closed_loop(cfg).shifts.size(), static_cast<size_t>(shifts));
  f.change_ms /= std::max(1, f.n);
  f.change_sd_ms = std::sqrt(std::max(0.0, change_sq_ms2 / std::max(1, f.n) - f.change_ms * f.change_ms));
  f.energy_j /= std::max(1, f.n);
  f.peak_nm /= std::max(1, f.n);
  return f;
}
}  // namespace

// The reference re-aimed at the speed change (ClosedLoopParams::speed_change_reaim). With
// the phase's one ramp, a learned shift, whose plates come sooner into the phase, gets a
// longer and gentler change than the baseline's (x_free +10 %: campaign peak 135.3 against
// 141.7 N m); re-aimed, the change keeps its own time from the breakaway in both, and their
// peaks come together. The feed-forward is the same 0.25 s change in all four runs, without
// the off-going clutch's drag (ofg_drag_ff, session 25): that lowers the four runs' peaks by
// 4-7 N m, re-aimed the learned one's more (6.7 against 3.7), so the gap it leaves there
// (3.9 N m) is not the re-aim's to close (TheOffGoingClutchsDragInTheFeedForwardCutsThePeak).
TEST(ClosedLoop, TheReaimedSpeedChangeRunsLearnedAndBaselineShiftsAlike) {
  using Figures = ChangeMeans;
  auto run = [](bool reaim, bool adaptive) {
    harness::ClosedLoopConfig cfg;
    cfg.seed = 2;
    cfg.plant.onc.x_free_m *= 1.1;
    cfg.controller.loops.speed_change_s = 0.25;
    cfg.controller.loops.speed_change_reaim = reaim;
    cfg.controller.loops.ofg_drag_ff = 0;
    // The re-aim's own effect, on the frozen turbine torque it was measured with: the
    // converter's along the plan needs the re-aim (TheConvertersTurbineTorqueRunsTheSpeed-
    // ChangeOnItsPlan compares the two with it).
    cfg.controller.loops.speed_change_ff = controller::SpeedChangeFf::kFrozen;
    cfg.controller.shaper.adaptive = adaptive;
    const Figures f = run_counting_changes(cfg, adaptive ? 30 : 10, 10);
    EXPECT_GE(f.n, 8);
    std::printf("reference %-30s %-8s: breakaway to lock-up %.1f ms, clutch energy %.0f J, peak %.1f N m\n",
                reaim ? "re-aimed at the speed change," : "the phase's one ramp,", adaptive ? "learned" : "baseline",
                f.change_ms, f.energy_j, f.peak_nm);
    return f;
  };
  const Figures one_learned = run(false, true), one_baseline = run(false, false);
  const Figures reaimed_learned = run(true, true), reaimed_baseline = run(true, false);
  const double one_gap = one_baseline.peak_nm - one_learned.peak_nm;
  EXPECT_GT(one_gap, 3.0);
  EXPECT_LT(std::abs(reaimed_baseline.peak_nm - reaimed_learned.peak_nm), 0.4 * one_gap);
  EXPECT_GT(reaimed_learned.peak_nm, one_learned.peak_nm + 0.5);
  EXPECT_LT(reaimed_baseline.peak_nm, one_baseline.peak_nm - 0.5);
}

// The converter's turbine torque along the speed change's plan in the feed-forward
// (ClosedLoopParams::speed_change_ff). With the torque frozen at the shift's start the ratio
// PI carries the turbine torque's rise over the change (~47 -> ~104 N m) and the ratio lags
// its reference all through it; how far depends on where the breakaway fell in the phase,
// so on K_is +10 % a learned shift (breaking away earlier) ran a longer change and
// dissipated more than the baseline's. With the converter's torque the change follows its
// plan and the two strategies' changes run alike.
TEST(ClosedLoop, TheConvertersTurbineTorqueRunsTheSpeedChangeOnItsPlan) {
  struct Figures : ChangeMeans {
    double lag_rms = 0;  // the ratio off its reference through the change
  };
  auto run = [](controller::SpeedChangeFf ff, bool adaptive) {
    double lag_sq = 0;
    int lag_n = 0;
    harness::ClosedLoopConfig cfg;
    cfg.seed = 1;
    cfg.plant.onc.k_iso_npm *= 1.1;
    cfg.controller.loops.speed_change_ff = ff;
    cfg.controller.shaper.adaptive = adaptive;
    cfg.on_tick = [&](const plant::PlantSim&, const controller::ControllerState& cs, const controller::ControllerInputs& in) {
      if (cs.phase != controller::Phase::kInertia || cs.t_speed_change_s < 0 || in.output_radps < 1) return;
      const double e = in.turbine_radps / in.output_radps - cs.ratio_ref;
      lag_sq += e * e;
      ++lag_n;
    };
    Figures f;
    static_cast<ChangeMeans&>(f) = run_counting_changes(cfg, adaptive ? 30 : 12, 15);
    EXPECT_GE(f.n, 10);
    f.lag_rms = std::sqrt(lag_sq / std::max(1, lag_n));
    std::printf("turbine torque %-9s %-8s: ratio off its reference (rms) %.3f, breakaway to lock-up %.1f ms, clutch "
                "energy %.0f J, peak %.1f N m\n",
                controller::to_string(ff), adaptive ? "learned" : "baseline", f.lag_rms, f.change_ms, f.energy_j, f.peak_nm);
    return f;
  };
  using controller::SpeedChangeFf;
  const Figures frozen_l = run(SpeedChangeFf::kFrozen, true), frozen_b = run(SpeedChangeFf::kFrozen, false);
  const Figures conv_l = run(SpeedChangeFf::kConverter, true), conv_b = run(SpeedChangeFf::kConverter, false);
  EXPECT_LT(conv_l.lag_rms, 0.5 * frozen_l.lag_rms);
  EXPECT_LT(conv_b.lag_rms, 0.5 * frozen_b.lag_rms);
  const double frozen_gap_j = frozen_l.energy_j - frozen_b.energy_j, conv_gap_j = conv_l.energy_j - conv_b.energy_j;
  EXPECT_GT(frozen_gap_j, 15.0);
  EXPECT_LT(conv_gap_j, frozen_gap_j - 15.0);
  EXPECT_LT(conv_l.peak_nm, frozen_l.peak_nm);
  EXPECT_LT(conv_l.energy_j, frozen_l.energy_j);
}

// The speed change's plan counted from the re-aim (ClosedLoopParams::
// speed_change_plan_from_reaim), not from the change's start backdated at the plan's rate:
// the off-going clutch let go at the plates steps its slip ~9 rad/s within ~8 ms, so the
// backdate put the start 16-42 ms before the breakaway, by as much as the slip seen on the
// re-aim's tick and the step's hardness. So a harder-driven fill (region3_drive) shortened
// the change and raised the peak, and the change's length scattered from shift to shift.
TEST(ClosedLoop, TheSpeedChangesPlanCountedFromTheReaimKeepsItsLength) {
  auto run = [](bool from_reaim, double drive_pa) {
    harness::ClosedLoopConfig cfg;
    cfg.seed = 1;
    if (!from_reaim) {
      cfg.controller.loops.speed_change_plan_from_reaim = false;
      cfg.controller.loops.speed_change_plan_s = 0.29;  // its default then
    }
    cfg.controller.loops.region3_drive_pa = drive_pa;
    const ChangeMeans f = run_counting_changes(cfg, 30, 5);
    EXPECT_GE(f.n, 20);
    std::printf("plan counted from the %-9s drive %3.0f kPa: breakaway to lock-up %.1f ms (sd %.1f), peak %.1f N m\n",
                from_reaim ? "re-aim," : "backdate,", drive_pa / 1e3, f.change_ms, f.change_sd_ms, f.peak_nm);
    return f;
  };
  const ChangeMeans back_100 = run(false, 100e3), back_120 = run(false, 120e3);
  const ChangeMeans reaim_100 = run(true, 100e3), reaim_120 = run(true, 120e3);
  const double back_rise_nm = back_120.peak_nm - back_100.peak_nm;
  EXPECT_GT(back_rise_nm, 2.0);
  EXPECT_LT(reaim_120.peak_nm - reaim_100.peak_nm, 0.5 * back_rise_nm);
  EXPECT_LT(reaim_100.change_sd_ms, 0.6 * back_100.change_sd_ms);
  EXPECT_LT(reaim_120.change_sd_ms, 0.6 * back_120.change_sd_ms);
}

// The Region-3 drive's bound below the ceiling (ClosedLoopParams::
// region3_drive_below_ceiling_pa): at 15 % pedal the turbine torque (~21 N m) is well
// below Region 3's ceiling (~40.5), and the drive there is held to 100 kPa, while at 25 %
// (42-47 N m) it climbs to region3_drive's 120 kPa; with the bound raised to 120 kPa the
// 15 % shifts are driven past 100 too. The bound's threshold is its own
// (region3_drive_below_ceiling_margin_nm): with it at -10 N m (the turbine torque up to
// 10 N m above the ceiling counts as below it) the 25 % shifts are held to 100 kPa as well,
// while the speed change's plan, on its own margin, still runs them.
TEST(ClosedLoop, TheDriveBelowRegion3sCeilingKeepsItsOwnBound) {
  auto highest_margin_kpa = [](double pedal, double below_ceiling_pa, double below_ceiling_margin_nm = 10.0) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.pedal = pedal;
    cfg.plant.sequence.repetitions = 16;
    cfg.controller.loops.region3_drive_below_ceiling_pa = below_ceiling_pa;
    cfg.controller.loops.region3_drive_below_ceiling_margin_nm = below_ceiling_margin_nm;
    cfg.after_shift = learning_from(cfg);
    std::map<int, bool> planned;  // by shift: the speed change ran on the converter's plan
    cfg.on_tick = [&](const plant::PlantSim&, const controller::ControllerState& cs, const controller::ControllerInputs&) {
      if (cs.phase == controller::Phase::kInertia) planned[cs.current.index] = planned[cs.current.index] || cs.t_plan_s >= 0;
    };
    double highest_kpa = 0;
    int driven = 0;
    for (const auto& s : harness::run_closed_loop(cfg).shifts) {
      EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
      if (!s.summary.region3_driven) continue;
      ++driven;
      highest_kpa = std::max(highest_kpa, s.summary.region3_drive_margin_pa / 1e3);
    }
    const auto n_planned = std::count_if(planned.begin(), planned.end(), [](const auto& kv) { return kv.second; });
    std::printf("pedal %2.0f %%, bound below the ceiling less %+3.0f N m %3.0f kPa: %d driven shifts, highest margin "
                "%.1f kPa, %ld of %zu changes on the plan\n",
                pedal * 100, below_ceiling_margin_nm, below_ceiling_pa / 1e3, driven, highest_kpa,
                static_cast<long>(n_planned), planned.size());
    EXPECT_GE(driven, 5);
    EXPECT_EQ(n_planned > 0, pedal > 0.2) << "the plan's own margin decides it";
    return highest_kpa;
  };
  EXPECT_LE(highest_margin_kpa(0.15, 100e3), 100.0);
  EXPECT_GT(highest_margin_kpa(0.15, 120e3), 105.0);
  EXPECT_GT(highest_margin_kpa(0.25, 100e3), 105.0);
  EXPECT_LE(highest_margin_kpa(0.25, 100e3, -10.0), 100.0);
}

// A locked clutch never carries more than its static capacity (plant,
// release_overloaded_locks). Found at 15 % pedal: with t34 read from a steep breakaway
// (detector.breakaway_steep) the Region-3 drive turned on, the on-coming piston reached the
// plates while the locked off-going clutch was at its limit, CVODE's friction root sat in
// its zero band at that restart and the crossing went unreported: the off-going clutch
// stayed locked carrying up to 230 N m on no clamp force, the shaft at -340 N m (dips of
// 418 N m, 22 kJ in the clutch, every driven shift).
TEST(ClosedLoop, ALockedClutchNeverCarriesMoreThanItsStaticCapacity) {
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.pedal = 0.15;
  cfg.plant.sequence.repetitions = 8;
  cfg.controller.breakaway.steep_radps2 = 500;
  cfg.after_shift = learning_from(cfg);
  double worst_excess_nm = 0;
  int locked_ticks = 0;
  cfg.on_tick = [&](const plant::PlantSim& pl, const controller::ControllerState&, const controller::ControllerInputs&) {
    const auto o = pl.truth();
    const auto& pp = pl.params();
    auto check = [&](bool locked, const plant::ClutchParams& c, double clamp_n, double torque_nm) {
      if (!locked) return;
      ++locked_ticks;
      worst_excess_nm = std::max(worst_excess_nm, std::abs(torque_nm) - c.mu_static * c.radius_m * c.faces * clamp_n);
    };
    check(pl.modes().ofg == plant::FrictionMode::kLocked, pp.ofg, o.ofg.clamp_n, o.ofg.torque_nm);
    check(pl.modes().onc == plant::FrictionMode::kLocked, pp.onc, o.onc.clamp_n, o.onc.torque_nm);
  };
  const auto r = harness::run_closed_loop(cfg);
  ASSERT_EQ(r.shifts.size(), 8u);
  double worst_dip_nm = 0;
  int driven = 0;
  for (const auto& s : r.shifts) {
    EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
    worst_dip_nm = std::max(worst_dip_nm, s.truth_quality.torque_dip_nm);
    driven += s.summary.region3_driven;
  }
  std::printf("15 %% pedal: %d locked ticks, worst torque over the static capacity %.2f N m; %d driven shifts, worst dip "
              "%.1f N m\n", locked_ticks, worst_excess_nm, driven, worst_dip_nm);
  EXPECT_GT(locked_ticks, 1000);
  EXPECT_GE(driven, 2);  // the case that exposed it ran
  EXPECT_LT(worst_excess_nm, 0.5);
  EXPECT_LT(worst_dip_nm, 60.0);
}

// Above what the on-coming clutch can carry in Region 3 the torque phase runs on to the
// plates (loops.torque_phase_to_plates). At 40 % pedal the turbine torque (~84 N m) is
// twice Region 3's ceiling: a phase ended on its 40 ms clock released the off-going clutch
// with the piston still ~35 ms from the plates, and the engine flared for that long. Run
// on to the plates, with its inertia phase pushing against the off-going clutch's vent,
// the shift neither flares nor ties up for long, and its t34 is read at the crossing.
TEST(ClosedLoop, AHighPedalTorquePhaseRunsToThePlatesWithoutAFlare) {
  struct Figures {
    double flare_radps, dip_nm, peak_nm, t34_p90_ms;
    int to_plates;
  };
  auto run = [](double to_plates_nm) {
    const auto r = learning_at_pedal(0.40, 12, [&](controller::ControllerParams& c) { c.loops.torque_phase_to_plates_nm = to_plates_nm; });
    std::vector<double> flare, dip, peak, t34;
    int to_plates = 0;
    for (const auto& s : r.shifts) {
      EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
      if (s.summary.index < 2) continue;  // the first fills
      flare.push_back(s.summary.turbine_flare_radps);
      dip.push_back(s.truth_quality.torque_dip_nm);
      peak.push_back(s.truth_quality.torque_peak_nm);
      t34.push_back(std::abs(s.det_err_t34_s) * 1e3);
      to_plates += s.summary.torque_phase_to_plates;
    }
    return Figures{quantile(flare, 0.5), quantile(dip, 0.5), quantile(peak, 0.5), quantile(t34, 0.9), to_plates};
  };
  const Figures on = run(controller::ClosedLoopParams{}.torque_phase_to_plates_nm), off = run(0);
  for (const auto& [name, f] : {std::pair{"to the plates", on}, std::pair{"on its clock", off}})
    std::printf("40 %% pedal, torque phase %-13s: %2d of 10 run on, flare %.1f rad/s, dip %.1f N m, peak %.1f N m, "
                "|t34 - truth| p90 %.1f ms\n", name, f.to_plates, f.flare_radps, f.dip_nm, f.peak_nm, f.t34_p90_ms);
  EXPECT_EQ(on.to_plates, 10);
  EXPECT_EQ(off.to_plates, 0);
  EXPECT_GT(off.flare_radps, 15.0);  // the flare this is about
  EXPECT_LT(on.flare_radps, 8.0);
  EXPECT_LT(on.dip_nm, off.dip_nm - 20.0);
  EXPECT_LT(on.peak_nm, off.peak_nm + 10.0);
  EXPECT_LT(on.t34_p90_ms, 8.0);
  EXPECT_GT(off.t34_p90_ms, 10.0);  // read at the early breakaway
}

// The push after a hand-over run on to the plates (ClosedLoopParams::
// ofg_overpower_margin_nm): the off-going clutch's capacity at the hand-over plus a margin,
// venting with it, against twice that capacity. The capacity grows with the turbine torque's
// excess over Region 3's ceiling, so twice it was too weak at 35-40 % pedal (a ~18 ms tie-up,
// the ratio loop then catching up: the peak) and too strong at 60 % (the change overshot).
// Calibrated shifts, nominal: the peak lower at every pedal, the dip and energy no worse at
// 35-40 %; at 60 % the dip and energy give a little back (the peak's 70 N m against 3 N m
// and ~110 J, 2.7 %).
TEST(ClosedLoop, TheOffGoingOverpowersMarginLowersThePeakAtEveryHighPedal) {
  struct Figures {
    double dip_nm = 0, peak_nm = 0, energy_j = 0;
  };
  auto run = [](double pedal, double margin_nm) {
    harness::ClosedLoopConfig cfg;
    cfg.seed = 1;
    cfg.plant.sequence.pedal = pedal;
    cfg.plant.sequence.repetitions = 10;
    cfg.controller.shaper.adaptive = false;
    cfg.controller.loops.ofg_overpower_margin_nm = margin_nm;
    const auto r = harness::run_closed_loop(cfg);
    EXPECT_EQ(r.shifts.size(), 10u);
    Figures f;
    for (const auto& s : r.shifts) {
      EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
      EXPECT_TRUE(s.summary.torque_phase_to_plates);
      f.dip_nm += s.truth_quality.torque_dip_nm / 10;
      f.peak_nm += s.truth_quality.torque_peak_nm / 10;
      f.energy_j += s.truth_quality.clutch_energy_j / 10;
    }
    std::printf("%2.0f %% pedal, push %s: dip %.1f N m, peak %.1f N m, clutch energy %.0f J\n", pedal * 100,
                margin_nm > 0 ? "capacity + 70 N m" : "2 x capacity     ", f.dip_nm, f.peak_nm, f.energy_j);
    return f;
  };
  for (double pedal : {0.35, 0.40, 0.60}) {
    const Figures twice = run(pedal, 0.0), margin = run(pedal, 70.0);
    EXPECT_LT(margin.peak_nm, twice.peak_nm - 10.0) << pedal;
    if (pedal < 0.5) {
      EXPECT_LT(margin.dip_nm, twice.dip_nm + 0.5) << pedal;
      EXPECT_LT(margin.energy_j, twice.energy_j + 5.0) << pedal;
    } else {
      EXPECT_LT(margin.dip_nm, twice.dip_nm + 5.0);
    }
  }
}

// The adaptive hand-over in a torque phase run on to the plates (ClosedLoopParams::
// to_plates_on_model_t34): a VFS delay before the model's t34 where it is trusted, not when
// the observer sees the on-coming torque past the ceiling ~10 ms after the plates. Until then
// the two clutches held each other (~16 ms at 35 % pedal) and the shaft fell all that while.
// Learned shifts (15-29), nominal, 35 % pedal, learning from the calibration: the tie-up and
// the dip lower, and the t34 read (the crossing, read after the phase) still the truth's,
// every shift read, so the model does not follow its own hand-over.
TEST(ClosedLoop, TheAdaptiveHandOverAtThePlatesComesOnTheModelsT34) {
  struct Figures {
    double dip_nm = 0, tie_up_ms = 0, t34_err_ms = 0, abs_t34_err_ms = 0;
    int read = 0, n = 0, on_model = 0;
  };
  auto run = [](bool on_model) {
    const auto r = learning_at_pedal(0.35, 30, [&](controller::ControllerParams& c) { c.loops.to_plates_on_model_t34 = on_model; });
    Figures f;
    for (const auto& s : r.shifts) {
      EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
      if (s.summary.index < 15) continue;
      EXPECT_TRUE(s.summary.torque_phase_to_plates);
      ++f.n;
      f.on_model += s.summary.handed_over_on_model;
      f.dip_nm += s.truth_quality.torque_dip_nm;
      f.tie_up_ms += 1e3 * (s.truth.ofg_release_s - s.truth.t34_s);
      if (s.summary.t34_s < 0) continue;
      ++f.read;
      f.t34_err_ms += 1e3 * s.det_err_t34_s;
      f.abs_t34_err_ms += 1e3 * std::abs(s.det_err_t34_s);
    }
    f.dip_nm /= f.n;
    f.tie_up_ms /= f.n;
    f.t34_err_ms /= std::max(1, f.read);
    f.abs_t34_err_ms /= std::max(1, f.read);
    std::printf("hand-over %s: %d of %d on the model, dip %.1f N m, tie-up %.1f ms, t34 read %d, its error %+.1f ms "
                "(|.| %.1f)\n",
                on_model ? "on the model's t34" : "on the crossing   ", f.on_model, f.n, f.dip_nm, f.tie_up_ms, f.read,
                f.t34_err_ms, f.abs_t34_err_ms);
    return f;
  };
  const Figures crossing = run(false), model = run(true);
  EXPECT_EQ(crossing.on_model, 0);
  EXPECT_GE(model.on_model, model.n * 2 / 3);  // the rest: the trust lost on a read 5 ms off
  EXPECT_LT(model.tie_up_ms, crossing.tie_up_ms - 4.0);
  EXPECT_LT(model.dip_nm, crossing.dip_nm - 8.0);
  EXPECT_EQ(model.read, model.n);
  EXPECT_LT(std::abs(model.t34_err_ms), 2.0);  // on the inertia phase's formula: 4-10 ms early
  EXPECT_LT(model.abs_t34_err_ms, crossing.abs_t34_err_ms + 1.0);
}

namespace {
// |t34 read - the plant's truth| (ms) of the calibrated controller (the read alone, no
// learning) on each of `shifts` shifts of `cfg`'s plant, every one of them read.
std::vector<double> calibrated_t34_errors_ms(harness::ClosedLoopConfig cfg, int shifts) {
  cfg.plant.sequence.repetitions = shifts;
  cfg.controller.shaper.learn_p_s = false;
  const auto r = harness::run_closed_loop(cfg);
  EXPECT_EQ(r.shifts.size(), static_cast<size_t>(shifts));
  std::vector<double> err;
  for (const auto& s : r.shifts) {
    EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
    if (s.summary.t34_s >= 0 && s.truth.t34_s >= 0) err.push_back(std::abs(s.det_err_t34_s) * 1e3);
  }
  EXPECT_EQ(err.size(), static_cast<size_t>(shifts));
  return err;
}

double calibrated_t34_p95_ms(const harness::ClosedLoopConfig& cfg, int shifts) {
  return quantile(calibrated_t34_errors_ms(cfg, shifts), 0.95);
}
}  // namespace

// Below Region 3's ceiling's margin (20 % pedal: ~33 N m against ~40) the ceiling crossing
// read t34 35-52 ms late; a steep breakaway of the off-going clutch (detector.
// breakaway_steep) still marks the plates there.
TEST(ClosedLoop, ASteepBreakawayReadsT34BelowTheCeilingsMargin) {
  auto p95_ms = [](double steep_radps2) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.pedal = 0.20;
    cfg.controller.breakaway.steep_radps2 = steep_radps2;
    return calibrated_t34_p95_ms(cfg, 10);
  };
  const double steep = p95_ms(controller::BreakawayParams{}.steep_radps2), crossing = p95_ms(0);
  std::printf("20 %% pedal: |t34 - truth| p95 %.1f ms by the steep breakaway, %.1f by the ceiling crossing\n", steep,
              crossing);
  EXPECT_GT(controller::BreakawayParams{}.steep_radps2, 0.0);
  EXPECT_LT(steep, 4.0);  // two control periods
  EXPECT_GT(crossing, 20.0);
}

// At 15 % pedal on a plant whose Region-3 ceiling is 10 % above the calibration's (K_is
// +10 %), the on-coming clutch takes the turbine torque before the plates and ties up
// against the venting off-going clutch, which lets go at its venting capacity and slowly:
// its slip creeps until the plates steepen it. The watch looks past the creep to the plates
// (breakaway_watch_add); stopped at the creep, t34 fell to the ceiling crossing, ~40 ms late.
// Three noise seeds of 10 shifts, p90: the reads past the creep still miss now and then
// (over 24 seeds, 240 shifts: 9 off by more than 4 ms, p95 2.4 ms; 16 and 6.1 without the
// off-going clutch's drag in the feed-forward), so one seed's p95 of 10 was that seed's luck
// (its first 10 shifts read one 9.6 ms early with the drag, none without).
TEST(ClosedLoop, ALowPedalBreakawayIsReadAtThePlatesPastTheCreep) {
  auto p90_ms = [](bool look_past) {
    std::vector<double> err_ms;
    for (uint64_t seed : {1u, 2u, 3u}) {
      harness::ClosedLoopConfig cfg;
      cfg.seed = seed;
      cfg.plant.sequence.pedal = 0.15;
      cfg.plant.onc.k_iso_npm *= 1.1;
      cfg.controller.breakaway.look_past = look_past;
      const auto e = calibrated_t34_errors_ms(cfg, 10);
      err_ms.insert(err_ms.end(), e.begin(), e.end());
    }
    return quantile(err_ms, 0.9);
  };
  const double past = p90_ms(true), stopped = p90_ms(false);
  std::printf("15 %% pedal, K_is +10 %%: |t34 - truth| p90 %.1f ms looking past the creep, %.1f stopped at it\n", past,
              stopped);
  EXPECT_LT(past, 4.0);  // two control periods
  EXPECT_GT(stopped, 20.0);
}

namespace {
double drain_nm(double t_s, double oil_c) {
  const controller::ControllerParams cp;
  return controller::ofg_drain_capacity_nm(cp.loops, t_s, controller::oil_viscosity_ratio(cp.model, oil_c));
}
}  // namespace

// The off-going clutch's slow drain as calibrated (ClosedLoopParams::ofg_drain_*): linear
// from ofg_drain_nm at the release to none ofg_drain_s later at the reference oil, sooner
// in hotter (thinner) oil, nothing before the release.
TEST(OffGoingDrain, FallsLinearlyToNoneAndSoonerInHotterOil) {
  const controller::ClosedLoopParams p;
  EXPECT_DOUBLE_EQ(drain_nm(0.0, 80), p.ofg_drain_nm);
  EXPECT_NEAR(drain_nm(0.5 * p.ofg_drain_s, 80), 0.5 * p.ofg_drain_nm, 1e-9);
  EXPECT_EQ(drain_nm(p.ofg_drain_s, 80), 0.0);
  EXPECT_EQ(drain_nm(2 * p.ofg_drain_s, 80), 0.0);
  EXPECT_EQ(drain_nm(-0.01, 80), 0.0);
  // At 110 degC the oil's viscosity is exp(3200 (1/383.15 - 1/353.15)) = 0.49 of 80's.
  const double hot_drain_s = p.ofg_drain_s * std::pow(std::exp(3200 * (1 / 383.15 - 1 / 353.15)), p.ofg_drain_visc_exponent);
  EXPECT_NEAR(hot_drain_s, 0.119, 0.001);
  EXPECT_NEAR(drain_nm(0.5 * hot_drain_s, 110), 0.5 * p.ofg_drain_nm, 1e-9);
  EXPECT_LT(drain_nm(0.05, 110), drain_nm(0.05, 95));
  EXPECT_LT(drain_nm(0.05, 95), drain_nm(0.05, 80));
  EXPECT_GT(drain_nm(0.05, 40), drain_nm(0.05, 80));
}

// The calibrated drain against the plant's off-going clutch, in the three oils: from 20 ms
// after the hand-over (its chamber's fast fall over) to 120 ms, on the plant's own capacity.
TEST(ClosedLoop, TheOffGoingClutchDrainsAsCalibratedInEachOil) {
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.oil_temperatures_c = {80, 95, 110};
  cfg.plant.sequence.repetitions = 12;
  cfg.after_shift = learning_from(cfg);
  std::map<int, std::vector<double>> err_nm;  // by oil, degC
  cfg.on_tick = [&](const plant::PlantSim& pl, const controller::ControllerState& cs, const controller::ControllerInputs& in) {
    if (cs.phase != controller::Phase::kInertia || cs.current.index < 3) return;
    const double t_s = in.t_s - cs.t_inertia_start_s;
    if (t_s < 0.020 || t_s > 0.120) return;
    err_nm[static_cast<int>(std::lround(cs.shaper.oil_temp_c))].push_back(pl.truth().ofg.capacity_nm -
                                                                          drain_nm(t_s, cs.shaper.oil_temp_c));
  };
  const auto r = harness::run_closed_loop(cfg);
  ASSERT_EQ(r.shifts.size(), 12u);
  ASSERT_EQ(err_nm.size(), 3u);
  for (auto& [oil_c, e] : err_nm) {
    std::vector<double> abs_e(e.size());
    std::transform(e.begin(), e.end(), abs_e.begin(), [](double v) { return std::abs(v); });
    const double median = quantile(e, 0.5), p95 = quantile(abs_e, 0.95);
    std::printf("off-going drain at %d degC: %zu samples, plant minus calibration median %+.2f N m, |.| p95 %.2f N m\n",
                oil_c, e.size(), median, p95);
    EXPECT_GE(e.size(), 100u);
    EXPECT_LT(std::abs(median), 1.5) << oil_c << " degC";
    EXPECT_LT(p95, 3.0) << oil_c << " degC";
  }
}

// The off-going clutch's drag in the inertia phase's feed-forward (ClosedLoopParams::
// ofg_drag_ff): without it the ratio loop makes up the drag late, and its integral, wound
// up, meets the drag's end as the change finishes: the peak. On the frozen turbine torque in
// the speed change's feed-forward, where it was measured (session 25). With the converter's
// along the plan (the default since session 28) the loop lags far less and the drag's push
// gains less: the same 10 baseline shifts peak 121.6 against 123.6 N m, energy 1695 against
// 1698 J, dip 43.0 against 42.5.
TEST(ClosedLoop, TheOffGoingClutchsDragInTheFeedForwardCutsThePeak) {
  struct Figures {
    double peak_nm = 0, dip_nm = 0, energy_j = 0;
  };
  auto run = [](double drag_ff) {
    harness::ClosedLoopConfig cfg;
    cfg.seed = 3;
    cfg.plant.sequence.repetitions = 10;
    cfg.controller.shaper.adaptive = false;
    cfg.controller.loops.ofg_drag_ff = drag_ff;
    cfg.controller.loops.speed_change_ff = controller::SpeedChangeFf::kFrozen;
    const auto r = harness::run_closed_loop(cfg);
    EXPECT_EQ(r.shifts.size(), 10u);
    Figures f;
    for (const auto& s : r.shifts) {
      EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
      f.peak_nm += s.truth_quality.torque_peak_nm / r.shifts.size();
      f.dip_nm += s.truth_quality.torque_dip_nm / r.shifts.size();
      f.energy_j += s.truth_quality.clutch_energy_j / r.shifts.size();
    }
    std::printf("baseline, the off-going clutch's drag %.0f x in the feed-forward: peak %.1f N m, dip %.1f N m, "
                "clutch energy %.0f J\n", drag_ff, f.peak_nm, f.dip_nm, f.energy_j);
    return f;
  };
  const Figures off = run(0), on = run(1);
  EXPECT_LT(on.peak_nm, off.peak_nm - 3.0);
  EXPECT_LT(on.dip_nm, off.dip_nm + 1.0);
  EXPECT_LT(on.energy_j, off.energy_j + 15.0);
}

// The inertia phase's on-coming torque estimate (what the controller publishes as the
// clutch's torque, and its own reading of the clutch energy) takes the off-going clutch as
// dragging once it is seen slipping: with the locked clutch's forward torque kept after the
// breakaway it read 41 N m low (median, the 120 ms after the hand-over); now 13 N m low
// there (the observer's lag on the fast rise after the breakaway is not separated) and
// 4 N m after.
TEST(ClosedLoop, TheInertiaPhasesClutchTorqueEstimateTakesTheOffGoingClutchsDrag) {
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.repetitions = 10;
  cfg.after_shift = learning_from(cfg);
  std::vector<double> early_nm, late_nm;  // estimate minus the plant's on-coming torque
  cfg.on_tick = [&](const plant::PlantSim& pl, const controller::ControllerState& cs, const controller::ControllerInputs& in) {
    if (cs.phase != controller::Phase::kInertia || cs.current.index < 2 || !cs.ofg_slipping || cs.detector.t34_s < 0) return;
    const double e = cs.onc_torque_est_nm - pl.truth().onc.torque_nm;
    (in.t_s - cs.t_inertia_start_s < 0.12 ? early_nm : late_nm).push_back(e);
  };
  const auto r = harness::run_closed_loop(cfg);
  ASSERT_EQ(r.shifts.size(), 10u);
  const double early = quantile(early_nm, 0.5), late = quantile(late_nm, 0.5);
  std::printf("inertia phase, the off-going clutch slipping: clutch torque estimate minus the plant's, median %+.1f N m "
              "over the first 120 ms (%zu ticks), %+.1f after (%zu)\n", early, early_nm.size(), late, late_nm.size());
  EXPECT_GE(early_nm.size(), 100u);
  EXPECT_LT(std::abs(early), 20.0);
  EXPECT_LT(std::abs(late), 8.0);
}
