// The t23 / t34 detector on synthetic clutch-torque traces with the observer's noise:
// the hinge fit finds the start of a slow ramp, pure noise is never taken for torque,
// and the Region-3 ceiling crossing is interpolated and lag compensated.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "clutch_hil/controller/feedback.hpp"

using namespace clutch_hil::controller;

namespace {
constexpr double kDt = 0.002;
// Torque c + b max(0, t - tau) with white noise, at 2 ms from t0.
std::vector<double> hinge_trace(double t0, double n, double tau, double c, double b, double sigma, uint64_t seed,
                                std::vector<double>& t) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<double> y;
  t.clear();
  for (int i = 0; i < n; ++i) {
    const double ti = t0 + i * kDt;
    t.push_back(ti);
    y.push_back(c + b * std::max(0.0, ti - tau) + noise(rng));
  }
  return y;
}
}  // namespace

TEST(HingeFit, FindsTheStartOfASlowRampUnderNoise) {
  // 150 ms of nothing, then 80 N m/s (a slow Region 3) for 100 ms, noise 2.5 N m.
  double worst = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    std::vector<double> t;
    const auto y = hinge_trace(1000.0, 125, 1000.150, -8.0, 80.0, 2.5, seed, t);
    const HingeFit h = fit_hinge(t, y);
    ASSERT_TRUE(h.ok);
    worst = std::max(worst, std::abs(h.tau_s - 1000.150));
    EXPECT_NEAR(h.offset, -8.0, 1.0);
    EXPECT_NEAR(h.slope, 80.0, 40.0);
  }
  std::printf("hinge fit: worst |tau error| %.1f ms over 20 noisy traces\n", worst * 1e3);
  EXPECT_LT(worst, 0.025);  // the slow ramp's first N m are under the noise: ~20 ms is what it allows
}

TEST(Detector, NeverTakesPureNoiseForTorque) {
  DetectorParams p;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    std::vector<double> t;
    const auto y = hinge_trace(5.0, 200, 1e9, -20.0, 0.0, 3.0, seed, t);
    DetectorState s;
    for (size_t i = 0; i < t.size(); ++i) detector_add(s, t[i], y[i], 40.0, p);
    EXPECT_LT(s.t23_s, 0) << "seed " << seed;
  }
}

TEST(Detector, DetectsT23AndTheCeilingCrossingLagCompensated) {
  DetectorParams p;
  p.t23_lag_s = 0.0;  // synthetic: no observer chain
  p.lag_s = 0.010;
  std::vector<double> t;
  // Capacity from 0.2 s at 200 N m/s: crosses a 40 N m ceiling at 0.4 s (seen 10 ms later).
  const auto y = hinge_trace(0.0, 300, 0.210, 5.0, 200.0, 1.5, 7, t);
  DetectorState s;
  for (size_t i = 0; i < t.size(); ++i) detector_add(s, t[i], y[i], 40.0, p);
  ASSERT_GE(s.t23_s, 0);
  ASSERT_GE(s.t34_s, 0);
  EXPECT_NEAR(s.t23_s, 0.210, 0.008);
  EXPECT_NEAR(s.offset_nm, 5.0, 1.0);
  EXPECT_NEAR(s.t34_s, 0.400, 0.0075);  // 0.210 + 40/200, lag removed; ~2.5 ms sigma at this noise
}

// The off-going clutch's breakaway in its slip (turbine speed noise 1.4 rad/s), shaped as
// on the plant: the slip falls to about -15 rad/s within ~10 ms, where the ratio loop takes
// it. Its onset is found within a control period or so; a clutch that holds is never taken
// for one that let go.
TEST(Breakaway, LocatesTheSlipOnsetOfTheOffGoingClutch) {
  BreakawayParams p;
  std::vector<double> errors;
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> noise(0.0, 1.4);
    BreakawayState s;
    const double onset = 0.0607;
    for (int i = 0; i < 100 && s.t34_s < 0; ++i) {
      const double t = i * kDt;
      const double slip = t > onset ? -15.0 * (1.0 - std::exp(-(t - onset) / 0.006)) : 0.0;
      breakaway_add(s, t, slip + noise(rng), p);
    }
    ASSERT_GE(s.t34_s, 0) << "seed " << seed;
    errors.push_back(std::abs(s.t34_s - onset));
  }
  std::sort(errors.begin(), errors.end());
  std::printf("breakaway: |onset error| p50 %.2f ms, p90 %.2f ms over 40 noisy slips\n", 1e3 * errors[20], 1e3 * errors[36]);
  EXPECT_LT(errors[20], 0.0025);
  EXPECT_LT(errors[36], 0.004);
}

TEST(Breakaway, AHoldingClutchIsNotTakenForBreakaway) {
  BreakawayParams p;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    std::mt19937_64 rng(100 + seed);
    std::normal_distribution<double> noise(0.0, 1.4);
    BreakawayState s;
    for (int i = 0; i < 150; ++i) breakaway_add(s, i * kDt, noise(rng), p);
    EXPECT_LT(s.t34_s, 0) << "seed " << seed;
  }
}
