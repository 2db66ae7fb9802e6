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

TEST(KinkFit, FindsWhereALineSteepens) {
  std::vector<double> errors;
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    std::mt19937_64 rng(200 + seed);
    std::normal_distribution<double> noise(0.0, 1.4);
    std::vector<double> t, y;
    const double tau = 0.0313;
    for (int i = 0; i < 25; ++i) {
      t.push_back(i * kDt);
      y.push_back(2.0 + 400.0 * t.back() + 3000.0 * std::max(0.0, t.back() - tau) + noise(rng));
    }
    const KinkFit k = fit_kink(t, y, 0);
    ASSERT_TRUE(k.ok) << "seed " << seed;
    EXPECT_GT(k.sse_line, k.sse);
    EXPECT_NEAR(k.slope_after, 3400.0, 800.0) << "seed " << seed;
    errors.push_back(std::abs(k.tau_s - tau));
  }
  std::sort(errors.begin(), errors.end());
  std::printf("kink: |tau error| p50 %.2f ms, p90 %.2f ms over 40 noisy lines\n", 1e3 * errors[20], 1e3 * errors[36]);
  EXPECT_LT(errors[20], 0.0015);
  EXPECT_LT(errors[36], 0.003);
}

TEST(KinkFit, IgnoresTheSamplesBeforeItsStart) {
  // A step far before `from` must not move the kink found after it.
  std::vector<double> t, y;
  for (int i = 0; i < 40; ++i) {
    t.push_back(i * kDt);
    const double ti = t.back();
    y.push_back((ti < 0.02 ? -50.0 : 0.0) + 300.0 * ti + 2000.0 * std::max(0.0, ti - 0.061));
  }
  const KinkFit k = fit_kink(t, y, 12);
  ASSERT_TRUE(k.ok);
  EXPECT_NEAR(k.tau_s, 0.061, 2e-4);
  EXPECT_NEAR(k.slope_before, 300.0, 5.0);
  EXPECT_NEAR(k.slope_after, 2300.0, 25.0);
  EXPECT_FALSE(fit_kink(t, y, 35).ok);  // too few samples after `from`
}

namespace {
// The off-going clutch tied up against an on-coming clutch that took the turbine torque in
// Region 3 (traced at 15 % pedal, K_is +10 %): it lets go at `creep` and the slip creeps at
// ~450 rad/s^2 until the plates at `plates`, where the on-coming clutch's jump to Region 4
// steepens it to ~3500 rad/s^2 for ~8 ms (then the ratio loop takes it). Returns -slip.
double creeping_slip(double t, double creep, double plates, double creep_radps2 = 450.0) {
  double s = creep_radps2 * std::max(0.0, t - creep);
  if (t > plates) s += 25.0 * (1.0 - std::exp(-(t - plates) / 0.007));
  return -s;
}
}  // namespace

// Where only a steep breakaway may decide t34, the slow creep before it is looked past and
// the plates found; the plain hinge stops at the creep, too slow to be taken.
TEST(Breakaway, TheWatchLooksPastASlowCreepToTheSteepBreakawayAtThePlates) {
  BreakawayParams p;
  std::vector<double> errors;
  int plain_right = 0;  // the plain hinge's steep reads within 4 ms of the plates
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    std::mt19937_64 rng(300 + seed);
    std::normal_distribution<double> noise(0.0, 1.4);
    BreakawayState watch, plain;
    const double creep = 0.0405, plates = 0.0633;
    for (int i = 0; i < 120 && (watch.t34_s < 0 || watch.provisional); ++i) {
      const double t = i * kDt, slip = creeping_slip(t, creep, plates) + noise(rng);
      breakaway_watch_add(watch, t, slip, p);
      breakaway_add(plain, t, slip, p);
    }
    ASSERT_GE(watch.t34_s, 0) << "seed " << seed;
    EXPECT_GE(watch.slope_radps2, p.steep_radps2);
    if (plain.t34_s >= 0 && plain.slope_radps2 >= p.steep_radps2 && std::abs(plain.t34_s - plates) < 0.004) ++plain_right;
    errors.push_back(std::abs(watch.t34_s - plates));
  }
  std::sort(errors.begin(), errors.end());
  std::printf("breakaway watch past a creep: |t34 error| p50 %.2f ms, p90 %.2f ms over 40; the plain hinge right on %d\n",
              1e3 * errors[20], 1e3 * errors[36], plain_right);
  EXPECT_LT(errors[20], 0.002);
  EXPECT_LT(errors[36], 0.004);
  EXPECT_LT(plain_right, 4);
}

// A creep with no plates after it (350 rad/s^2, the middle of the traced creeps' range).
TEST(Breakaway, TheWatchTakesNoSlowCreepForT34) {
  BreakawayParams p;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    std::mt19937_64 rng(400 + seed);
    std::normal_distribution<double> noise(0.0, 1.4);
    BreakawayState s;
    for (int i = 0; i < 150; ++i) breakaway_watch_add(s, i * kDt, creeping_slip(i * kDt, 0.05, 1.0, 350.0) + noise(rng), p);
    EXPECT_LT(s.t34_s, 0) << "seed " << seed;
    EXPECT_GE(s.slow_t34_s, 0) << "seed " << seed;  // it did see the creep
  }
}

TEST(Breakaway, TheWatchReadsASteepBreakawayAsThePlainHingeDoes) {
  BreakawayParams p;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    std::mt19937_64 rng(500 + seed);
    std::normal_distribution<double> noise(0.0, 1.4);
    BreakawayState watch, plain;
    for (int i = 0; i < 100 && plain.t34_s < 0; ++i) {
      const double t = i * kDt, slip = creeping_slip(t, 1.0, 0.0607) + noise(rng);
      breakaway_watch_add(watch, t, slip, p);
      breakaway_add(plain, t, slip, p);
    }
    ASSERT_GE(plain.t34_s, 0) << "seed " << seed;
    EXPECT_EQ(watch.t34_s, plain.t34_s) << "seed " << seed;
  }
}

// A recorded slip (the plant through the real codec, 15 % pedal, K_is +10 %, the calibrated
// controller with the speed change's feed-forward, noise seed 1, shift 1; w_t - r1 w_o in
// rad/s every 2 ms from the inertia phase's start, 174 ms into the shift). The off-going
// clutch lets go at 245.3 ms; its slip falls to -8 rad/s by 260 (a creep steep enough to be
// held, the hinge's 638 rad/s^2) and stays there until the plates at 263.4, where it jumps
// to -35 by 272 and the ratio loop takes it back to -12 by 292. The kink's a + b fitted over
// a window that runs on into that recovery fell below twice the creep's slope while it
// settled, the held creep stood and t34 was read at 250.2, 13 ms early.
TEST(Breakaway, TheWatchFindsThePlatesPastAHeldCreepWhoseJumpTheLoopTakesBack) {
  const double slip_radps[] = {
      -0.811, -1.879, -0.053, 0.655, -1.413, -1.062, -0.824, -0.774, 2.884, -1.707,
      -1.596, 0.115, -1.187, 0.446, -0.046, -0.525, 0.546, -0.118, 1.502, 1.363,
      1.886, 1.850, -0.410, 0.088, -1.051, 1.467, 0.434, 0.380, -1.233, 0.433,
      -1.434, -0.623, -1.230, 1.447, 0.479, 0.057, 0.607, -2.226, -0.671, 0.390,
      -2.052, -4.398, -6.055, -8.055, -8.067, -6.755, -9.123, -24.654, -29.477, -35.007,
      -31.405, -32.109, -29.386, -26.297, -22.516, -15.947, -16.837, -13.366, -13.176, -11.737,
      -13.547, -15.499, -18.710, -20.139, -23.039, -28.344, -31.845, -28.451, -30.383, -30.237,
      -33.013, -27.019, -29.626, -30.435,
  };
  const double t0_s = 0.174, plates_s = 0.2634;
  BreakawayParams p;
  BreakawayState watch;
  bool held = false;
  for (size_t i = 0; i < std::size(slip_radps) && (watch.t34_s < 0 || watch.provisional); ++i) {
    breakaway_watch_add(watch, t0_s + kDt * static_cast<double>(i), slip_radps[i], p);
    held = held || watch.provisional;
  }
  std::printf("recorded slip: t34 %.1f ms (plates %.1f), a + b %.0f rad/s^2, held first %d\n", 1e3 * watch.t34_s,
              1e3 * plates_s, watch.slope_radps2, held);
  EXPECT_TRUE(held);  // the case it is about
  EXPECT_FALSE(watch.provisional);
  EXPECT_LT(std::abs(watch.t34_s - plates_s), 0.004);
  EXPECT_GE(watch.slope_radps2, p.clearly_steep * p.steep_radps2);
}

// A breakaway steep but not clearly so (at 25 % pedal they run 560-1500 rad/s^2), then the
// speed change's steady ~240 rad/s^2: held, nothing steeper found past it, and kept.
TEST(Breakaway, TheWatchKeepsAHeldBreakawayWhenNothingSteeperFollows) {
  BreakawayParams p;
  int held = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    std::mt19937_64 rng(600 + seed);
    std::normal_distribution<double> noise(0.0, 1.4);
    BreakawayState watch, plain;
    const double onset = 0.0607;
    for (int i = 0; i < 150; ++i) {
      const double t = i * kDt;
      const double u = std::max(0.0, t - onset);
      const double slip = -(15.0 * (1.0 - std::exp(-u / 0.02)) + 240.0 * u) + noise(rng);
      breakaway_watch_add(watch, t, slip, p);
      breakaway_add(plain, t, slip, p);
      if (watch.provisional) held += 1;
    }
    ASSERT_GE(plain.t34_s, 0) << "seed " << seed;
    EXPECT_FALSE(watch.provisional);
    EXPECT_EQ(watch.t34_s, plain.t34_s) << "seed " << seed;
  }
  EXPECT_GT(held, 0);  // the case it is about: some were held
}
