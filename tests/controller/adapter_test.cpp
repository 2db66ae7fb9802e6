// The theta0 adapter on the model's own nonlinear map: a "true" clutch is the low-order
// model with other K1, K2; from 25 initial conditions (5 x 5 grid across the bounds, F0
// nominal, as the thesis's section 3.3.3) the adapter must drive e = (e_t23, e_t34) to
// zero. And F0 from Region-4 (pressure, torque) samples.
#include "clutch_hil/controller/adapter.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <functional>
#include <random>

using namespace clutch_hil::controller;

namespace {
std::vector<double> baseline_commands() {
  std::vector<double> c;
  for (double t = 0; t < 1.2; t += 0.002) c.push_back(t < 0.1 ? 600e3 : t < 0.3 ? 140e3 + 1e5 * t : 160e3 + 9e5 * (t - 0.3));
  return c;
}

// The "true" clutch: the low-order model with other flow coefficients than the calibration.
ClutchModelParams true_clutch(ClutchModelParams m) {
  m.k1_fill *= 1.6;
  m.k2_fill *= 0.7;
  return m;
}

int run_grid(JacobianMethod method, int* worst_updates) {
  const ClutchModelParams calib;
  const auto cmd = baseline_commands();
  const Eigen::Vector2d t_true = model_event_times(cmd, 0.002, 80, true_clutch(calib));
  AdapterParams p;
  p.jacobian.method = method;
  p.identify_f0 = false;
  int converged = 0;
  *worst_updates = 0;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) {
      ClutchModelParams m = calib;
      AdapterState a = initial_adapter_state(calib);
      a.u = Theta0(0.3 + 0.5 * i, 0.3 + 0.5 * j, 1.0, 1.0);  // 0.3 .. 2.3 of calibration
      apply_theta0(a, m);
      int ok_run = 0, n = 0;
      for (n = 1; n <= 30 && ok_run < 3; ++n) {
        ShiftEvidence ev;
        ev.cmd_pa = cmd;
        ev.e = model_event_times(cmd, 0.002, 80, m) - t_true;
        ok_run = ev.e.cwiseAbs().maxCoeff() <= 0.005 ? ok_run + 1 : 0;
        a = adapter_update(a, ev, m, p);
      }
      if (ok_run >= 3) {
        ++converged;
        *worst_updates = std::max(*worst_updates, n - 1);
      }
    }
  return converged;
}
}  // namespace

TEST(Adapter, ConvergesFromAGridOfInitialConditions) {
  for (auto m : {JacobianMethod::kKalman, JacobianMethod::kRls, JacobianMethod::kLms}) {
    int worst = 0;
    const int n = run_grid(m, &worst);
    std::printf("method %d: %d of 25 initial conditions converged (|e| <= 5 ms on 3 consecutive shifts), slowest in %d shifts\n",
                static_cast<int>(m), n, worst);
    if (m == JacobianMethod::kKalman) {
      EXPECT_GE(n, 24);
    }
  }
}

TEST(Adapter, StaysInsideThePhysicalBounds) {
  const ClutchModelParams calib;
  ClutchModelParams m = calib;
  AdapterState a = initial_adapter_state(calib);
  AdapterParams p;
  p.identify_f0 = false;
  const auto cmd = baseline_commands();
  for (int n = 0; n < 20; ++n) {
    ShiftEvidence ev;
    ev.cmd_pa = cmd;
    ev.e = Eigen::Vector2d(0.5, 0.5);  // an absurd error: the model far too slow, always
    a = adapter_update(a, ev, m, p);
    for (int i = 0; i < 3; ++i) {
      EXPECT_GE(a.u[i], p.lo[i] - 1e-12);
      EXPECT_LE(a.u[i], p.hi[i] + 1e-12);
    }
  }
}

namespace {
struct NoisyRun {
  double timing_ms;   // noise-free model vs truth at the end, max of the two times
  double log_k1;      // log(K1 / K1 of the truth) at the end
};
// `shifts` shifts whose detected times carry white noise (sigma per time), F0 held, from an
// initial (K1, K2) scale.
NoisyRun noisy_run(const AdapterParams& base, double k1, double k2, uint64_t seed, double sd23_s, double sd34_s, int shifts) {
  const ClutchModelParams calib;
  const auto cmd = baseline_commands();
  const ClutchModelParams truth = true_clutch(calib);
  const Eigen::Vector2d t_true = model_event_times(cmd, 0.002, 80, truth);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n23(0.0, sd23_s), n34(0.0, sd34_s);
  AdapterParams p = base;
  p.identify_f0 = false;
  p.lo[2] = p.hi[2] = 1.0;
  ClutchModelParams m = calib;
  AdapterState a = initial_adapter_state(calib);
  a.u = Theta0(k1, k2, 1.0, 1.0);
  apply_theta0(a, m);
  for (int s = 0; s < shifts; ++s) {
    ShiftEvidence ev;
    ev.cmd_pa = cmd;
    const double d23 = n23(rng), d34 = n34(rng);
    ev.e = model_event_times(cmd, 0.002, 80, m) - t_true + Eigen::Vector2d(d23, d34);
    a = adapter_update(a, ev, m, p);
  }
  return {(model_event_times(cmd, 0.002, 80, m) - t_true).cwiseAbs().maxCoeff() * 1e3, std::log(m.k1_fill / truth.k1_fill)};
}
}  // namespace

// Detected times scatter (~15 ms on the plant). With full steps, a Jacobian re-learned from
// noisy error changes, stall re-initialisation and a line search judged on noisy times,
// the adapter chases that noise; the noise-robust settings (the model's finite-difference
// Jacobian kept, no re-initialisation or line search, a decaying gain) settle where the
// errors are zero on average. Judged on the noise-free model-vs-truth error after 40
// noisy shifts, mean over initial conditions and noise seeds.
TEST(Adapter, NoiseRobustSettingsAverageNoisyDetections) {
  auto final_error = [&](const AdapterParams& p) {
    double sum_ms = 0;
    int n = 0;
    for (uint64_t seed = 1; seed <= 4; ++seed)
      for (double k1 : {0.5, 1.0, 2.0}) {
        sum_ms += noisy_run(p, k1, 1.0, seed, 0.015, 0.015, 40).timing_ms;
        ++n;
      }
    return sum_ms / n * 1e-3;
  };
  AdapterParams thesis;
  thesis.window_shifts = 1;  // the last shift's errors, as the thesis
  thesis.k_prior_s = 0;
  const double full = final_error(thesis), robust = final_error(noise_robust(thesis));
  std::printf("15 ms detection noise, 40 shifts: model vs truth %.1f ms with the thesis's settings, %.1f ms noise-robust\n",
              full * 1e3, robust * 1e3);
  EXPECT_LT(robust, 0.7 * full);
}

namespace {
struct Spread {
  double timing_ms, k1_rms, k1_range;
};
// 30 shifts with the plant's detection scatter (t23 sigma 5 ms, t34 2 ms), over 4 corners of
// the initial-condition grid x 4 noise seeds.
Spread spread_of(const AdapterParams& p) {
  std::vector<double> lk;
  double timing = 0, sq = 0;
  for (uint64_t seed = 1; seed <= 4; ++seed)
    for (auto [k1, k2] : {std::pair{0.5, 0.5}, {0.5, 2.0}, {2.0, 0.5}, {2.0, 2.0}}) {
      const NoisyRun r = noisy_run(p, k1, k2, seed, 0.005, 0.002, 30);
      timing += r.timing_ms;
      sq += r.log_k1 * r.log_k1;
      lk.push_back(r.log_k1);
    }
  const auto [lo, hi] = std::minmax_element(lk.begin(), lk.end());
  const double n = static_cast<double>(lk.size());
  return {timing / n, std::sqrt(sq / n), std::exp(*hi - *lo) - 1};
}
}  // namespace

// With the thesis's last-shift errors each shift's detection noise moves theta0 along the
// weak K1/K2 direction; the window's mean error, re-evaluated at the current theta0, averages
// it. Judged where the noise shows: K1's distance from the truth after 30 shifts.
TEST(Adapter, AWindowOfShiftsAveragesTheDetectionNoise) {
  AdapterParams last;
  last.window_shifts = 1;
  last.k_prior_s = 0;  // the window alone (the truth here is far from the calibration)
  last.adapt_stroke = false;  // the thesis's theta0: with L2 free too and no prior, K1 has a plane to wander in
  AdapterParams window = last;
  window.window_shifts = 8;
  const Spread a = spread_of(last), b = spread_of(window);
  std::printf("last shift: model vs truth %.2f ms, K1 rms %.1f %%, range %.0f %% | window of 8: %.2f ms, %.1f %%, %.0f %%\n",
              a.timing_ms, 100 * a.k1_rms, 100 * a.k1_range, b.timing_ms, 100 * b.k1_rms, 100 * b.k1_range);
  EXPECT_LT(b.k1_rms, 0.6 * a.k1_rms);
  EXPECT_LT(b.timing_ms, a.timing_ms);
}

// Where the two times cannot decide (F0 left free: three unknowns, two equations, a line of
// exact solutions), runs from different initial conditions stop at different points of it;
// the K prior picks the point nearest the calibration, the same from every start, and the
// times stay fitted.
TEST(Adapter, TheKPriorSettlesRunsFromDifferentStartsAtOnePoint) {
  const ClutchModelParams calib;
  const auto cmd = baseline_commands();
  const Eigen::Vector2d t_true = model_event_times(cmd, 0.002, 80, true_clutch(calib));
  auto run = [&](double prior_s, double& k1_range, double& worst_ms) {
    double lo = 1e9, hi = -1e9;
    worst_ms = 0;
    for (auto [k1, k2, f0] : {std::tuple{0.5, 0.5, 0.9}, {0.5, 2.0, 1.1}, {2.0, 0.5, 1.1}, {2.0, 2.0, 0.9}}) {
      AdapterParams p;
      p.identify_f0 = false;
      p.k_prior_s = prior_s;
      ClutchModelParams m = calib;
      AdapterState a = initial_adapter_state(calib);
      a.u = Theta0(k1, k2, f0, 1.0);
      apply_theta0(a, m);
      for (int s = 0; s < 40; ++s) {
        ShiftEvidence ev;
        ev.cmd_pa = cmd;
        ev.e = model_event_times(cmd, 0.002, 80, m) - t_true;
        a = adapter_update(a, ev, m, p);
      }
      lo = std::min(lo, std::log(a.u[0]));
      hi = std::max(hi, std::log(a.u[0]));
      worst_ms = std::max(worst_ms, 1e3 * (model_event_times(cmd, 0.002, 80, m) - t_true).cwiseAbs().maxCoeff());
    }
    k1_range = std::exp(hi - lo) - 1;
  };
  double free_range = 0, free_ms = 0, prior_range = 0, prior_ms = 0;
  run(0, free_range, free_ms);
  run(0.005, prior_range, prior_ms);
  std::printf("F0 free, 4 starts: K1 range %.0f %% (times within %.2f ms) without a prior, %.0f %% (%.2f ms) with 5 ms/unit\n",
              100 * free_range, free_ms, 100 * prior_range, prior_ms);
  EXPECT_LT(prior_range, free_range / 3);
  EXPECT_LT(prior_ms, 2.0);
}

// At one oil temperature the two times leave K1 against K2 to the prior; the model's K1
// follows the oil's fluidity and K2 does not, so shifts at 80, 95 and 110 degC pin the split.
// The "true" clutch has the calibration's times at 80 degC nearly (K1 x 0.7, K2 x 1.2, as the
// plant's against the calibration) but another split. With the window's shifts fitted per
// temperature group, runs from four starts settle at the true split within the campaign's 30
// shifts; the one mean error comes near on this noise-free data (the window's mix of
// temperatures changes shift to shift), but stops ~2 % off with its times ~2 ms out.
TEST(Adapter, ShiftsAtSeveralOilTemperaturesTellK1FromK2) {
  const ClutchModelParams calib;
  ClutchModelParams truth = calib;
  truth.k1_fill *= 0.7;
  truth.k2_fill *= 1.2;
  // A boost the contact comes after at every temperature here: where the boost ends about
  // at the contact (the 100 ms of baseline_commands at 95 degC), t23 jumps between the
  // boost's and the stroke pressure's crawl as K moves, and no step the line search tries
  // is better: the 2.0 / 0.5 start stalled 17 ms off.
  std::vector<double> cmd;
  for (double t = 0; t < 1.2; t += 0.002) cmd.push_back(t < 0.08 ? 600e3 : t < 0.3 ? 140e3 + 1e5 * t : 160e3 + 9e5 * (t - 0.3));
  const std::vector<double> temps{80, 95, 110};
  struct Result {
    double k_worst = 0, worst_ms = 0;  // the worst start's |log(K / K_true)| (K1 or K2), time error
  };
  auto run = [&](double group_c, int shifts) {
    Result r;
    for (auto [k1, k2] : {std::pair{0.5, 0.5}, {0.5, 2.0}, {2.0, 0.5}, {2.0, 2.0}}) {
      AdapterParams p;
      p.identify_f0 = false;
      p.lo[2] = p.hi[2] = 1.0;  // F0 known here: the split is the question
      p.temperature_group_c = group_c;
      ClutchModelParams m = calib;
      AdapterState a = initial_adapter_state(calib);
      a.u = Theta0(k1, k2, 1.0, 1.0);
      apply_theta0(a, m);
      for (int s = 0; s < shifts; ++s) {
        const double t = temps[static_cast<size_t>(s) % temps.size()];
        ShiftEvidence ev;
        ev.cmd_pa = cmd;
        ev.oil_temp_c = t;
        ev.e = model_event_times(cmd, 0.002, t, m) - model_event_times(cmd, 0.002, t, truth);
        a = adapter_update(a, ev, m, p);
      }
      r.k_worst = std::max({r.k_worst, std::abs(std::log(m.k1_fill / truth.k1_fill)),
                            std::abs(std::log(m.k2_fill / truth.k2_fill))});
      for (double t : temps)
        r.worst_ms = std::max(r.worst_ms, 1e3 * (model_event_times(cmd, 0.002, t, m) -
                                                 model_event_times(cmd, 0.002, t, truth)).cwiseAbs().maxCoeff());
    }
    return r;
  };
  const Result one = run(0, 30), grouped = run(5, 30);
  std::printf("oil at 80/95/110 degC, 4 starts, 30 shifts: worst K off the truth, worst time error: one mean %.1f %%, "
              "%.2f ms | per temperature %.1f %%, %.2f ms\n",
              100 * std::expm1(one.k_worst), one.worst_ms, 100 * std::expm1(grouped.k_worst), grouped.worst_ms);
  EXPECT_LT(grouped.k_worst, std::log(1.05));
  EXPECT_LT(grouped.worst_ms, 1.0);
  EXPECT_GT(one.worst_ms, 2 * grouped.worst_ms);
}

namespace {
// 30 shifts on the model's map from K1, K2 at (k1, k2) of the calibration, the detected times
// t_true + noise(): theta0 and the model after them, and the model's error then (noise-free).
struct MapRun {
  AdapterState a;
  ClutchModelParams m;
  Eigen::Vector2d e;
};
MapRun run_on_map(const AdapterParams& p, const ClutchModelParams& calib, const std::vector<double>& cmd,
                  const Eigen::Vector2d& t_true, double k1, double k2, const std::function<Eigen::Vector2d()>& noise = {}) {
  MapRun r{initial_adapter_state(calib), calib, Eigen::Vector2d::Zero()};
  r.a.u = Theta0(k1, k2, 1.0, 1.0);
  apply_theta0(r.a, r.m);
  for (int s = 0; s < 30; ++s) {
    ShiftEvidence ev;
    ev.cmd_pa = cmd;
    ev.e = model_event_times(cmd, 0.002, 80, r.m) - t_true + (noise ? noise() : Eigen::Vector2d::Zero());
    r.a = adapter_update(r.a, ev, r.m, p);
  }
  r.e = model_event_times(cmd, 0.002, 80, r.m) - t_true;
  return r;
}
}  // namespace

// Where the controller's model has the stroke geometry wrong (the clutch's x_max 10 % longer
// than the drawing's, K1 x 0.8 and K2 x 1.22 as the plant's timing wants on the nominal
// plant), K1 and K2 make up for it far from the calibration along the weak direction, and a
// prior of fixed weight holds them short of it, leaving the times off: on the plant the
// bias (e_t23 -3 ms) that kept x_max +10 % and x_free -10 % short of converging by the
// detected times. With the prior's weight cut where it would cost the fit more than
// k_prior_residual_s, the times fit, and runs from different starts still settle at one point.
TEST(Adapter, TheKPriorLeavesTheTimesWithinItsResidualWhereTheStrokeIsLonger) {
  const ClutchModelParams calib;
  ClutchModelParams truth = calib;
  truth.x_max_m *= 1.1; truth.k1_fill *= 0.8; truth.k2_fill *= 1.22;
  const auto cmd = baseline_commands();
  const Eigen::Vector2d t_true = model_event_times(cmd, 0.002, 80, truth);
  struct Result {
    double worst_ms = 0, mean_e23_ms = 0, k1_range = 0, k1_mid = 0;
  };
  auto run = [&](double residual_s, double sd23_s, double sd34_s) {
    Result r;
    std::vector<double> lk;
    for (uint64_t seed = 1; seed <= (sd23_s > 0 ? 4u : 1u); ++seed)
      for (auto [k1, k2] : {std::pair{0.5, 0.5}, {0.5, 2.0}, {2.0, 0.5}, {2.0, 2.0}}) {
        AdapterParams p;
        p.identify_f0 = false;
        p.lo[2] = p.hi[2] = 1.0;  // F0 known: the geometry is the question
        p.adapt_stroke = false;   // the geometry left to K1, K2: the cut's own case
        p.k_prior_residual_s = residual_s;
        std::mt19937_64 rng(seed);
        std::normal_distribution<double> n23(0.0, sd23_s > 0 ? sd23_s : 1), n34(0.0, sd34_s > 0 ? sd34_s : 1);
        const MapRun run = run_on_map(p, calib, cmd, t_true, k1, k2, [&]() -> Eigen::Vector2d {
          return sd23_s > 0 ? Eigen::Vector2d(n23(rng), n34(rng)) : Eigen::Vector2d::Zero();
        });
        r.worst_ms = std::max(r.worst_ms, 1e3 * run.e.cwiseAbs().maxCoeff());
        r.mean_e23_ms += 1e3 * run.e[0];
        lk.push_back(std::log(run.a.u[0]));
      }
    const auto [lo, hi] = std::minmax_element(lk.begin(), lk.end());
    r.mean_e23_ms /= static_cast<double>(lk.size());
    r.k1_range = std::exp(*hi - *lo) - 1;
    r.k1_mid = std::exp(0.5 * (*hi + *lo));
    return r;
  };
  const Result fixed = run(0, 0, 0), cut = run(0.001, 0, 0), cut_noisy = run(0.001, 0.005, 0.002),
               fixed_noisy = run(0, 0.005, 0.002);
  std::printf("x_max +10 %% in the clutch, 4 starts, 30 shifts: fixed 5 ms/unit prior: times within %.2f ms, K1 x%.2f "
              "(range %.0f %%) | cut to a 1 ms residual: %.2f ms, K1 x%.2f (%.0f %%)\n",
              fixed.worst_ms, fixed.k1_mid, 100 * fixed.k1_range, cut.worst_ms, cut.k1_mid, 100 * cut.k1_range);
  std::printf("  with the plant's scatter (t23 5 ms, t34 2 ms; 4 seeds): fixed e23 mean %.2f ms, worst %.2f, K1 range %.0f %% | "
              "cut %.2f ms, %.2f, %.0f %%\n",
              fixed_noisy.mean_e23_ms, fixed_noisy.worst_ms, 100 * fixed_noisy.k1_range, cut_noisy.mean_e23_ms,
              cut_noisy.worst_ms, 100 * cut_noisy.k1_range);
  EXPECT_GT(fixed.worst_ms, 1.2);  // the bias the fixed weight leaves
  EXPECT_LT(cut.worst_ms, 1.0);
  EXPECT_LT(cut.k1_range, 0.05);   // one point from every start
  EXPECT_LT(std::abs(cut_noisy.mean_e23_ms), 0.7 * std::abs(fixed_noisy.mean_e23_ms));
  EXPECT_LT(cut_noisy.k1_range, 0.3);
}


// Beyond the thesis: L2 = x_max - x_free, the Region-2 stroke, adapted with K1 and K2 (F0
// known). A clutch whose stroke is longer than the drawing's (x_max +10 %: L2 x 1.143), or
// whose plates sit nearer (x_free -10 %: L2 x 1.043, Region 3 x 0.9, which L2 cannot model),
// with the calibration's flow. With L2 held, K1 and K2 make up for the stroke far from the
// calibration and the K prior's pull leaves the times off; with L2 adapted the times fit,
// K1 and K2 stay near the calibration the prior pulls toward, and where the stroke is what
// differs, L2 is found.
TEST(Adapter, TheStrokeIsLearnedWhereItDiffersFromTheDrawing) {
  const ClutchModelParams calib;
  const auto cmd = baseline_commands();
  struct Result {
    double worst_ms = 0, k_worst = 0, l2_lo = 1e9, l2_hi = 0;
  };
  auto run = [&](const ClutchModelParams& truth, bool adapt_stroke) {
    const Eigen::Vector2d t_true = model_event_times(cmd, 0.002, 80, truth);
    Result r;
    for (auto [k1, k2] : {std::pair{0.5, 0.5}, {0.5, 2.0}, {2.0, 0.5}, {2.0, 2.0}, {1.0, 1.0}}) {
      AdapterParams p;
      p.identify_f0 = false;
      p.lo[2] = p.hi[2] = 1.0;
      p.adapt_stroke = adapt_stroke;
      p.k_prior_residual_s = 0;  // the prior's fixed weight: what L2 takes off it is the question
      const MapRun run = run_on_map(p, calib, cmd, t_true, k1, k2);
      r.worst_ms = std::max(r.worst_ms, 1e3 * run.e.cwiseAbs().maxCoeff());
      r.k_worst = std::max({r.k_worst, std::abs(std::log(run.a.u[0])), std::abs(std::log(run.a.u[1]))});
      const double l2 = (run.m.x_max_m - run.m.x_free_m) / (truth.x_max_m - truth.x_free_m);
      r.l2_lo = std::min(r.l2_lo, l2);
      r.l2_hi = std::max(r.l2_hi, l2);
    }
    return r;
  };
  ClutchModelParams longer = calib, nearer = calib;
  longer.x_max_m *= 1.1;
  nearer.x_free_m *= 0.9;
  const Result held = run(longer, false), learned = run(longer, true), held_n = run(nearer, false),
               learned_n = run(nearer, true);
  auto show = [](const char* what, const Result& r) {
    std::printf("  %-28s times within %.2f ms, K1 / K2 within x%.3f of the calibration, L2 / the clutch's %.3f .. %.3f\n",
                what, r.worst_ms, std::exp(r.k_worst), r.l2_lo, r.l2_hi);
  };
  std::printf("5 starts, 30 shifts, the K prior's fixed 5 ms/unit:\n");
  show("x_max +10 %, L2 held:", held);
  show("x_max +10 %, L2 adapted:", learned);
  show("x_free -10 %, L2 held:", held_n);
  show("x_free -10 %, L2 adapted:", learned_n);
  EXPECT_GT(held.worst_ms, 0.5);  // the bias the prior's pull leaves
  EXPECT_LT(learned.worst_ms, 0.1);
  EXPECT_LT(learned.k_worst, std::log(1.08));  // the flow found about where it is (x1.69 held)
  EXPECT_GT(learned.l2_lo, 0.98);
  EXPECT_LT(learned.l2_hi, 1.02);
  EXPECT_LT(learned_n.worst_ms, 0.5 * held_n.worst_ms);
  EXPECT_LT(learned_n.k_worst, held_n.k_worst);
}
