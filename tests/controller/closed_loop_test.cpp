// The controller against the real plant in the in-process closed loop: shifts complete,
// nothing is rejected on the bus, and the figures of each shift are printed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "closed_loop.hpp"

using namespace clutch_hil;

namespace {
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
  // The production strategy of section 3.2 (boost time and stroke pressure constants,
  // closed loop only from the torque feedback on): every result is compared with it.
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.repetitions = 4;
  cfg.controller.shaper.adaptive = false;
  const auto r = harness::run_closed_loop(cfg);
  print(r);
  ASSERT_EQ(r.shifts.size(), 4u);
  EXPECT_EQ(r.rejected_frames, 0u);
  for (const auto& s : r.shifts) {
    EXPECT_FALSE(s.summary.aborted) << s.summary.abort_reason;
    EXPECT_NEAR(s.summary.boost_time_s, cfg.controller.shaper.baseline_boost_s, 0.004);
  }
}

TEST(ClosedLoop, StrokePressureLearnedByUnderStroking) {
  // Section 3.4.2 with theta0 held: P_s is commanded low, raised within the shift while the
  // model piston goes back, and the converged values are averaged over shifts. Target:
  // within 3 % of the plant's true stroke pressure, (F0 - K x_free) / A, in <= 10 shifts.
  // The reversal is the model's piston's, so this finds the model's stroke pressure: it
  // matches the plant here because the calibration is the nominal plant's; a plant with
  // another F0 needs theta0's F0 right first.
  harness::ClosedLoopConfig cfg;
  cfg.plant.sequence.repetitions = 10;
  cfg.after_shift = harness::learning_hook(controller::AdapterParams{}, nullptr, /*adapt_theta0=*/false);
  std::vector<double> learned;
  auto hook = cfg.after_shift;
  cfg.after_shift = [&](const harness::ShiftRecord& r, controller::ControllerState& cs, controller::ControllerParams& cp) {
    hook(r, cs, cp);
    learned.push_back(cs.theta1.p_s_pa);
  };
  const auto r = harness::run_closed_loop(cfg);
  const auto& c = cfg.plant.onc;
  const double truth = (c.f0_n - c.k_return_npm * c.x_free_m) / c.area_m2;
  for (size_t i = 0; i < learned.size(); ++i)
    std::printf("shift %zu: learned P_s %.1f kPa (plant %.1f kPa, %+.2f %%)\n", i, learned[i] / 1e3, truth / 1e3,
                100 * (learned[i] - truth) / truth);
  ASSERT_EQ(learned.size(), 10u);
  EXPECT_LT(std::abs(learned.back() - truth) / truth, 0.03);
  EXPECT_EQ(r.rejected_frames, 0u);
}

// t23 / t34 from torque against the plant's truth on the 9 plants of section 3.3.3, the
// calibrated (non-learning) controller. The target is p95 within two control
// periods; what is reached is printed, and the test holds it from getting worse.
// Printed beside it, the noise limit: the Cramer-Rao bound for locating the plant's *true*
// clutch-torque curve in time, in white noise of the estimate's own high-frequency
// scatter, from its first 100 ms (perfect dynamics, the curve's shape known exactly).
// It comes out at ~1.4 ms sigma: the noise alone would allow the target. What the detector
// lacks is the curve: the torque's shape at contact varies from plant to plant, and the
// output shaft answers it through the converter and the shaft (a ~30 ms delay and a
// converter response that relaxes), which the estimate models only quasi-statically.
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
  // Per shift, for the noise limit: true clutch torque at every control tick of the fill and
  // torque phase, the estimate at the same ticks, and the true t23.
  struct Trace {
    std::vector<double> t_s, truth_nm, estimate_nm;
    double t23_s = -1;
  };
  std::vector<Trace> traces;
  auto q = [](std::vector<double> v, double f) {
    std::sort(v.begin(), v.end());
    return v.empty() ? -1.0 : v[std::min(v.size() - 1, static_cast<size_t>(f * static_cast<double>(v.size())))];
  };
  std::printf("%-10s %9s %9s %9s %9s %9s\n", "plant", "t23 mean", "t23 p50", "t23 p95", "t34 p50", "t34 p95");
  for (const Plant& pl : plants) {
    harness::ClosedLoopConfig cfg;
    cfg.plant.sequence.repetitions = 6;
    cfg.plant.onc.*pl.field *= pl.scale;
    cfg.controller.shaper.learn_p_s = false;
    Trace cur;
    cfg.on_tick = [&](const plant::PlantSim& ps, const controller::ControllerState& cs, const controller::ControllerInputs& in) {
      using controller::Phase;
      const bool fill = cs.phase == Phase::kBoost || cs.phase == Phase::kStroke || cs.phase == Phase::kTorque;
      if (fill && in.t_s - cs.current.start_s >= cfg.controller.tare_window_s) {
        cur.t_s.push_back(in.t_s);
        cur.truth_nm.push_back(ps.truth().onc.torque_nm);
        cur.estimate_nm.push_back(cs.onc_torque_raw_nm);
        if (ps.current_shift().t23_s >= 0) cur.t23_s = ps.current_shift().t23_s;
      }
      if (cs.summary_ready) {
        if (!cs.current.aborted && cur.t23_s >= 0) traces.push_back(cur);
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
                1e3 * q(e23, 0.5), 1e3 * q(e23, 0.95), 1e3 * q(e34, 0.5), 1e3 * q(e34, 0.95));
    all23.insert(all23.end(), e23.begin(), e23.end());
    all34.insert(all34.end(), e34.begin(), e34.end());
  }
  std::printf("all plants: t23 |error| p50 %.1f ms p95 %.1f ms; t34 p50 %.1f ms p95 %.1f ms (target p95 4 ms)\n",
              1e3 * q(all23, 0.5), 1e3 * q(all23, 0.95), 1e3 * q(all34, 0.5), 1e3 * q(all34, 0.95));
  // The noise limit. The estimate's scatter: its difference to the truth less that difference's
  // 21-sample running mean (the slow part is the estimate's dynamic error, not noise).
  double ss = 0;
  size_t n = 0;
  for (const Trace& tr : traces) {
    for (size_t i = 10; i + 10 < tr.t_s.size(); ++i) {
      double mean = 0;
      for (size_t j = i - 10; j <= i + 10; ++j) mean += tr.estimate_nm[j] - tr.truth_nm[j];
      const double d = tr.estimate_nm[i] - tr.truth_nm[i] - mean / 21.0;
      ss += d * d;
      ++n;
    }
  }
  ASSERT_GT(n, 1000u);
  const double sigma_nm = std::sqrt(ss / static_cast<double>(n));
  // Cramer-Rao bound on the time shift of a *known* torque curve in that white noise:
  // var >= sigma^2 / sum T'(t_i)^2 over the samples from t23 to t23 + 100 ms (or the end of
  // the torque phase). No estimator that does not know the curve can do better.
  std::vector<double> bound;
  for (const Trace& tr : traces) {
    double info = 0;
    for (size_t i = 1; i + 1 < tr.t_s.size(); ++i) {
      if (tr.t_s[i] < tr.t23_s || tr.t_s[i] > tr.t23_s + 0.100) continue;
      const double slope = (tr.truth_nm[i + 1] - tr.truth_nm[i - 1]) / (tr.t_s[i + 1] - tr.t_s[i - 1]);
      info += slope * slope;
    }
    if (info > 0) bound.push_back(sigma_nm / std::sqrt(info));
  }
  ASSERT_FALSE(bound.empty());
  std::printf("noise limit: estimate scatter %.1f N m per sample; Cramer-Rao bound on t23 from t23 + 100 ms of the "
              "exact curve: sigma p50 %.1f ms (1.96 sigma: %.1f ms), %zu shifts\n",
              sigma_nm, 1e3 * q(bound, 0.5), 1.96e3 * q(bound, 0.5), bound.size());
  EXPECT_LT(q(all23, 0.5), 0.020);
  EXPECT_LT(q(all23, 0.95), 0.040);
  EXPECT_LT(q(all34, 0.5), 0.020);
  EXPECT_LT(q(all34, 0.95), 0.040);
}
