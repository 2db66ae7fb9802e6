// The driveline observer (extended Kalman filter) and the onset test (GLR) on synthetic
// data: a driveline simulated here from the equations of driveline_observer.hpp (a second
// implementation, finely stepped), with the rig's sensor noise. The observer follows a
// clutch-torque ramp that the quasi-static balance reads at a fraction of its size, holds
// zero when told the clutch is free, and does not drift without torque; the onset test
// locates a ramp in white innovations and rarely fires on noise alone.
// (Against the real plant: ClosedLoop tests in closed_loop_test.cpp.)
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "clutch_hil/controller/driveline_observer.hpp"
#include "clutch_hil/controller/onset_glr.hpp"

using namespace clutch_hil::controller;

namespace {
constexpr double kDt = 0.002;

// The 1st-gear driveline of the header's equations, Euler at 50 us.
struct Driveline {
  double w_e = 240, w_o = 57, theta = 0, w_w = 57 / 3.2, obs = 0;
  double engine_torque_nm = 140, road_nm = 0;
  void settle(const DrivelineCalibration& c) {
    // Road load and twist for a steady drive at these speeds (pump = engine torque).
    for (int i = 0; i < 60; ++i) {
      const double tp = pump_torque_nm(c, w_e, c.ratio_1 * w_o);
      w_e += 0.5 * (engine_torque_nm - tp) / 5.0;  // Newton-ish toward the balance
    }
    const double tt = turbine_torque_nm(c, w_e, c.ratio_1 * w_o);
    theta = c.ratio_1 * tt / c.shaft_stiffness_nmprad;
    road_nm = c.final_drive * c.ratio_1 * tt;
    obs = c.shaft_stiffness_nmprad * theta;
  }
  void advance(const DrivelineCalibration& c, double tau_obs, double clutch_nm, double dt) {
    const int n = 40;
    const double h = dt / n;
    for (int i = 0; i < n; ++i) {
      const double w_t = c.ratio_1 * w_o, rel = w_o - c.final_drive * w_w;
      const double ts = c.shaft_stiffness_nmprad * theta + c.shaft_damping_nmsprad * rel;
      const double dwe = (engine_torque_nm - pump_torque_nm(c, w_e, w_t)) / c.engine_inertia_kgm2;
      const double dwo = (c.ratio_1 * turbine_torque_nm(c, w_e, w_t) - (c.ratio_1 - c.ratio_2) * clutch_nm - ts) /
                         (c.output_inertia_kgm2 + c.ratio_1 * c.ratio_1 * c.turbine_inertia_kgm2);
      const double dww = (c.final_drive * ts - road_nm) / c.vehicle_inertia_kgm2;
      obs += h / tau_obs * (c.shaft_stiffness_nmprad * theta - obs);
      w_e += h * dwe;
      w_o += h * dwo;
      theta += h * rel;
      w_w += h * dww;
    }
  }
};

struct Rig {
  DrivelineCalibration cal;
  DrivelineObserverParams p;
  Driveline d;
  std::mt19937_64 rng;
  std::normal_distribution<double> unit{0.0, 1.0};
  explicit Rig(uint64_t seed) : rng(seed) { d.settle(cal); }
  // Noise as the rig's sensors have it (the engine's at the per-frame level).
  DrivelineObserverInputs measure() {
    return {d.w_e + 1.4 * unit(rng), d.w_o + 0.10 * unit(rng), cal.ratio_1 * d.w_o + 1.3 * unit(rng),
            d.w_w + 0.015 * unit(rng), d.engine_torque_nm + 2.0 * unit(rng), d.obs + 4.0 * unit(rng)};
  }
};
}  // namespace

TEST(DrivelineObserver, FollowsAClutchTorqueRampThatTheQuasiStaticBalanceMisses) {
  double rms_kf = 0, rms_balance = 0;
  int n = 0;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Rig rig(seed);
    DrivelineObserverState s = driveline_observer_init(rig.measure(), rig.cal, rig.p);
    for (int i = 0; i < 500; ++i) {  // 1 s with the clutch free: the biases settle
      rig.d.advance(rig.cal, rig.p.observer_tau_s, 0.0, kDt);
      s = driveline_observer_step(s, rig.measure(), true, kDt, rig.cal, rig.p);
    }
    const double obs0 = rig.d.obs;
    const DrivelineCalibration& c = rig.cal;
    for (int i = 1; i <= 75; ++i) {  // 150 ms of a 300 N m/s ramp
      const double torque = 300.0 * i * kDt;
      rig.d.advance(rig.cal, rig.p.observer_tau_s, torque, kDt);
      s = driveline_observer_step(s, rig.measure(), false, kDt, rig.cal, rig.p);
      // The balance with the turbine torque and accelerations frozen (noise-free here).
      const double balance = (obs0 - rig.d.obs) / (c.ratio_1 - c.ratio_2);
      if (i * kDt >= 0.040) {
        rms_kf += std::pow(s.clutch_torque_nm() - torque, 2);
        rms_balance += std::pow(balance - torque, 2);
        ++n;
      }
    }
  }
  rms_kf = std::sqrt(rms_kf / n);
  rms_balance = std::sqrt(rms_balance / n);
  std::printf("clutch-torque error 40-150 ms into a 300 N m/s ramp: observer %.1f N m rms, quasi-static balance "
              "(noise-free) %.1f N m rms\n",
              rms_kf, rms_balance);
  // Its error is the lag of a filter tuned for the rig's noise (~15 ms on a ramp).
  EXPECT_LT(rms_kf, 7.0);
  EXPECT_LT(rms_kf, 0.5 * rms_balance);
}

TEST(DrivelineObserver, HoldsZeroWhileTheClutchIsFreeAndDoesNotDriftWithoutTorque) {
  Rig rig(7);
  DrivelineObserverState s = driveline_observer_init(rig.measure(), rig.cal, rig.p);
  for (int i = 0; i < 500; ++i) {
    rig.d.advance(rig.cal, rig.p.observer_tau_s, 0.0, kDt);
    s = driveline_observer_step(s, rig.measure(), true, kDt, rig.cal, rig.p);
    ASSERT_EQ(s.clutch_torque_nm(), 0.0);
    ASSERT_EQ(s.clutch_torque_sigma_nm(), 0.0);
  }
  double mean = 0;
  for (int i = 0; i < 250; ++i) {  // 0.5 s free to move, no torque
    rig.d.advance(rig.cal, rig.p.observer_tau_s, 0.0, kDt);
    s = driveline_observer_step(s, rig.measure(), false, kDt, rig.cal, rig.p);
    mean += s.clutch_torque_nm() / 250;
    ASSERT_TRUE(std::isfinite(s.clutch_torque_nm()));
  }
  EXPECT_NEAR(mean, 0.0, 2.0);
  EXPECT_GT(s.clutch_torque_sigma_nm(), 0.5);
}

namespace {
// A zero-torque observer in a realistic steady state: its gain, transition and innovation
// covariance are what the onset test is built from.
DrivelineObserverState settled_zero_torque_observer(const DrivelineCalibration& cal, const DrivelineObserverParams& p) {
  Rig rig(3);
  DrivelineObserverState s = driveline_observer_init(rig.measure(), cal, p);
  for (int i = 0; i < 500; ++i) {
    rig.d.advance(cal, p.observer_tau_s, 0.0, kDt);
    s = driveline_observer_step(s, rig.measure(), true, kDt, cal, p);
  }
  return s;
}

// White innovations with the filter's covariance S (L L' = S).
Eigen::Matrix<double, 5, 1> white_innovation(const Eigen::LLT<Eigen::Matrix<double, 5, 5>>& chol, std::mt19937_64& rng,
                                             std::normal_distribution<double>& unit) {
  Eigen::Matrix<double, 5, 1> n;
  for (int k = 0; k < 5; ++k) n(k) = unit(rng);
  return chol.matrixL() * n;
}

// |onset error| of the test p, sorted, over `runs` white-noise runs in which `signature`
// (scaled by `amplitude`) has its first effect at sample 40 (so the torque starts at sample
// 39): the declared onset, or (refined) the onset found again after the declaration, for
// which the signature must reach past the declaration by the refinement's span and window.
std::vector<double> onset_errors(DrivelineObserverState h0, const DrivelineCalibration& cal, const OnsetGlrParams& p,
                                 const std::vector<OnsetGlrState::Meas>& signature, double amplitude, bool refined,
                                 int runs = 40, int samples_after_onset = 1 << 20) {
  const Eigen::LLT<Eigen::Matrix<double, 5, 5>> chol(h0.innovation_cov);
  std::vector<double> errors;
  for (uint64_t seed = 1; seed <= static_cast<uint64_t>(runs); ++seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> unit(0.0, 1.0);
    OnsetGlrState g = onset_glr_start(h0, cal, kDt, p);
    const double t0 = 100.0, onset = t0 + 39 * kDt;
    const int end = 40 + std::min(static_cast<int>(signature.size()), samples_after_onset);
    for (int i = 0; i < end; ++i) {
      if (refined ? g.refined_s >= 0 : g.detected) break;
      h0.innovation = white_innovation(chol, rng, unit);
      if (i >= 40) h0.innovation += amplitude * signature[static_cast<size_t>(i - 40)];
      onset_glr_add(g, t0 + i * kDt, h0, p);
    }
    if (refined) onset_glr_refine_now(g, p);  // the samples end, as the torque phase does
    EXPECT_TRUE(refined ? g.refined_s >= 0 : g.detected) << "amplitude " << amplitude << " seed " << seed;
    errors.push_back(std::abs((refined ? g.refined_s : g.onset_s) - onset));
  }
  std::sort(errors.begin(), errors.end());
  return errors;
}

double median_onset_error(DrivelineObserverState h0, const DrivelineCalibration& cal, const OnsetGlrParams& p,
                          const std::vector<OnsetGlrState::Meas>& signature, double amplitude) {
  const auto e = onset_errors(h0, cal, p, signature, amplitude, false);
  return e[e.size() / 2];
}
}  // namespace

// The onset of a ramp is located as well as the driveline lets it be: a steep one within a
// few ms, one of the default fill's slope (~600 N m/s) only within ~10 (its Cramer-Rao
// bound is ~6 ms sigma: the shaft and converter pass the ramp's corner softly).
TEST(OnsetGlr, LocatesARampOnsetInWhiteInnovationsTheSteeperTheBetter) {
  const DrivelineCalibration cal;
  const DrivelineObserverParams op;
  DrivelineObserverState h0 = settled_zero_torque_observer(cal, op);
  OnsetGlrParams p;
  p.shape_tc_s = 0;  // the free step + ramp
  const OnsetGlrState reference = onset_glr_start(h0, cal, kDt, p);
  auto median_error = [&](double slope_nmps) { return median_onset_error(h0, cal, p, reference.ramp, slope_nmps); };
  const double steep = median_error(2000), fill = median_error(600);
  std::printf("onset of a ramp in white innovations, |error| p50: 2000 N m/s %.1f ms, 600 N m/s %.1f ms (40 runs each)\n",
              1e3 * steep, 1e3 * fill);
  EXPECT_LT(steep, 0.005);
  EXPECT_LT(fill, 0.015);
  EXPECT_LT(steep, fill);
}

// The fill's onset has a shape (a fast rise as the piston meets the isolation spring, then
// the pressure's ramp); with that shape calibrated, one amplitude is left to fit and the
// onset is located better than by the free step + ramp (the Cramer-Rao bound's "slope
// known" case). Both see the same shaped onset in the same white innovations.
TEST(OnsetGlr, ACalibratedShapeLocatesTheOnsetBetterThanAFreeStepAndRamp) {
  const DrivelineCalibration cal;
  const DrivelineObserverParams op;
  DrivelineObserverState h0 = settled_zero_torque_observer(cal, op);
  OnsetGlrParams shaped;  // the default: the calibrated shape
  ASSERT_GT(shaped.shape_tc_s, 0);
  OnsetGlrParams free = shaped;
  free.shape_tc_s = 0;
  const OnsetGlrState reference = onset_glr_start(h0, cal, kDt, shaped);
  // 9 N m of shape amplitude: the fill's contact on the plant (~1000 N m/s at first).
  auto median_error = [&](const OnsetGlrParams& p) { return median_onset_error(h0, cal, p, reference.shape, 9.0); };
  const double with_shape = median_error(shaped), with_step_ramp = median_error(free);
  std::printf("onset of the fill's shape in white innovations, |error| p50: shape %.1f ms, step + ramp %.1f ms (40 runs)\n",
              1e3 * with_shape, 1e3 * with_step_ramp);
  EXPECT_LT(with_shape, with_step_ramp);
}

// At the declaration the candidates near the onset have seen only the samples since, and
// the noise places the maximum early or late. In the controller the zero-torque filter's
// samples end with the torque phase, ~50 ms after the contact; found again then, among the
// candidates near the declared onset, each on at most the shape's window after it, the onset
// is closer (on the plant: campaign-like learning runs, t23 p95 13 -> 7-8 ms against the
// truth). Were the samples to run on much longer, later candidates would gain (printed).
TEST(OnsetGlr, TheOnsetFoundAgainWhenTheSamplesEndIsCloser) {
  const DrivelineCalibration cal;
  const DrivelineObserverParams op;
  DrivelineObserverState h0 = settled_zero_torque_observer(cal, op);
  const OnsetGlrParams p;  // the default: the calibrated shape, refinement on
  ASSERT_GT(p.refine_span_s, 0);
  OnsetGlrParams longer = p;
  longer.window = 120;
  const OnsetGlrState reference = onset_glr_start(h0, cal, kDt, longer);
  auto at = [](const std::vector<double>& e, double f) { return 1e3 * e[static_cast<size_t>(f * (e.size() - 1))]; };
  const int torque_phase = 25;  // samples from the onset to the end of the torque phase
  const auto declared = onset_errors(h0, cal, p, reference.shape, 9.0, false, 100, torque_phase);
  const auto refined = onset_errors(h0, cal, p, reference.shape, 9.0, true, 100, torque_phase);
  const auto long_run = onset_errors(h0, cal, p, reference.shape, 9.0, true, 100);
  std::printf("onset of the fill's shape in white innovations, |error| p50 / p90: declared %.1f / %.1f ms, found again "
              "when the samples end 50 ms after the onset %.1f / %.1f ms, with them running on %.1f / %.1f ms (100 runs)\n",
              at(declared, 0.5), at(declared, 0.9), at(refined, 0.5), at(refined, 0.9), at(long_run, 0.5), at(long_run, 0.9));
  EXPECT_LT(at(refined, 0.5), at(declared, 0.5));
  EXPECT_LT(at(refined, 0.9), at(declared, 0.9));
}

TEST(OnsetGlr, NoiseAloneRarelyPassesTheThreshold) {
  const DrivelineCalibration cal;
  const DrivelineObserverParams op;
  DrivelineObserverState h0 = settled_zero_torque_observer(cal, op);
  OnsetGlrParams p;
  const Eigen::LLT<Eigen::Matrix<double, 5, 5>> chol(h0.innovation_cov);
  int alarms = 0;
  const int runs = 200;
  for (int r = 0; r < runs; ++r) {
    std::mt19937_64 rng(1000 + r);
    std::normal_distribution<double> unit(0.0, 1.0);
    OnsetGlrState g = onset_glr_start(h0, cal, kDt, p);
    for (int i = 0; i < 75; ++i) {  // a fill's 150 ms
      h0.innovation = white_innovation(chol, rng, unit);
      onset_glr_add(g, i * kDt, h0, p);
    }
    alarms += g.detected ? 1 : 0;
  }
  std::printf("false onsets in %d fills of white noise: %d (threshold z %.1f)\n", runs, alarms, p.z);
  EXPECT_LE(alarms, runs / 50);
}
