// The low-order clutch model (2.11)-(2.14) on its own: the regions in order, the
// quasi-static pressure law, under-stroke reversal, Region-4 lag and delay, the low-pass
// on the 4 -> 3 return, and oil temperature in Region 1 and in the laminar flow.
#include "clutch_hil/controller/estimator.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace clutch_hil::controller;

namespace {
constexpr double kDt = 0.002;
struct Trace {
  std::vector<EstimatorState> s;
};
template <typename F>
Trace run(const ClutchModelParams& p, double seconds, F command, double temp_c = 80) {
  Trace tr;
  EstimatorState s = initial_estimator_state(p, 0);
  for (int k = 0; k < static_cast<int>(seconds / kDt); ++k) {
    s = estimator_step(s, command(s.t_s), temp_c, kDt, p);
    tr.s.push_back(s);
  }
  return tr;
}
}  // namespace

TEST(Estimator, BoostThenStrokeGoesThroughTheRegionsInOrder) {
  ClutchModelParams p;
  const Trace tr = run(p, 1.0, [](double t) { return t < 0.1 ? 600e3 : 140e3 + 100e3 * t + (t > 0.3 ? 2e6 * (t - 0.3) : 0); });
  int last = 0;
  for (const auto& s : tr.s) {
    EXPECT_GE(s.region, last) << "at t = " << s.t_s;  // no region is skipped backwards here
    last = s.region;
  }
  EXPECT_EQ(last, 4);
  const auto& f = tr.s.back();
  ASSERT_GT(f.t23_s, 0);
  ASSERT_GT(f.t34_s, f.t23_s);
  EXPECT_NEAR(tr.s[10].p_pa, model_stroke_pressure_pa(p), 1e-9);  // Region 1: constant (2.12)
}

TEST(Estimator, PressureFollowsTheQuasiStaticLawAndItsBounds) {
  ClutchModelParams p;
  EXPECT_NEAR(model_pressure_pa(p, p.x_max_m), (p.f0_n - p.k_return_npm * p.x_max_m) / p.area_m2, 1e-9);  // (2.6)
  EXPECT_NEAR(model_pressure_pa(p, 0), (p.f0_n + p.k_iso_npm * p.x_free_m) / p.area_m2, 1e-9);            // (2.7)
  // Continuous at x_free, steeper below it.
  EXPECT_NEAR(model_pressure_pa(p, p.x_free_m + 1e-12), model_pressure_pa(p, p.x_free_m), 1.0);
  const Trace tr = run(p, 2.0, [](double t) { return 80e3 + 100e3 * t; });
  for (const auto& s : tr.s)
    if (s.region == 2 || s.region == 3) { EXPECT_NEAR(s.p_pa, model_pressure_pa(p, s.x_m), 1e-6); }
}

TEST(Estimator, UnderStrokeReversesThePiston) {
  ClutchModelParams p;
  // Boost, then a stroke pressure below (2.6): the piston goes back (the signal the
  // stroke-pressure learning of section 3.4.2 looks for).
  const Trace tr = run(p, 0.6, [&](double t) { return t < 0.1 ? 600e3 : 0.8 * model_stroke_pressure_pa(p); });
  bool reversed = false;
  for (const auto& s : tr.s)
    if (s.t_s > 0.12 && s.reversed) reversed = true;
  EXPECT_TRUE(reversed);
}

TEST(Estimator, Region4IsALagWithDelay) {
  ClutchModelParams p;
  const Trace tr = run(p, 1.5, [](double t) { return t < 0.6 ? 600e3 : 1000e3; });
  ASSERT_EQ(tr.s[299].region, 4);  // at plates by 0.6 s
  const double p0 = tr.s[299].p_pa;
  // After the delay plus one time constant: 63 % of the step.
  const int k = 299 + static_cast<int>(std::lround((p.delay_s + p.region4_tau_s) / kDt));
  EXPECT_NEAR((tr.s[static_cast<size_t>(k)].p_pa - p0) / (1000e3 - p0), 0.63, 0.08);
  EXPECT_NEAR(tr.s[static_cast<size_t>(299 + 2)].p_pa, p0, 1.0);  // nothing before the delay
}

TEST(Estimator, ReturnFromRegion4IsSmoothed) {
  ClutchModelParams p;
  const Trace tr = run(p, 1.2, [](double t) { return t < 0.6 ? 600e3 : 100e3; });
  double biggest_drop_in_3 = 0, jump_at_return = -1;
  for (size_t i = 300; i < tr.s.size(); ++i) {
    if (tr.s[i - 1].region == 4 && tr.s[i].region == 3) jump_at_return = tr.s[i - 1].p_pa - tr.s[i].p_pa;
    if (tr.s[i - 1].region == 3 && tr.s[i].region == 3)
      biggest_drop_in_3 = std::max(biggest_drop_in_3, tr.s[i - 1].p_pa - tr.s[i].p_pa);
  }
  ASSERT_GE(jump_at_return, 0.0);  // it did return to Region 3
  EXPECT_LT(jump_at_return, 25e3);
  EXPECT_LT(biggest_drop_in_3, 5e3);  // per 2 ms tick
}

TEST(Estimator, ColdOilLengthensRegion1) {
  ClutchModelParams p;
  EXPECT_NEAR(region1_duration_s(p, 80), p.region1_s, 1e-12);
  EXPECT_GT(region1_duration_s(p, 20), 1.8 * p.region1_s);
}

// K1, the laminar part of the fill flow, scales with the oil's fluidity (estimator.hpp);
// Region 3's crawl, where the pressure drop is small and K1 carries most of the flow, is
// where the temperature shows. K2 (the orifice's turbulent part) does not take it.
TEST(Estimator, ColdOilSlowsTheLaminarFlowOnly) {
  ClutchModelParams p;
  EXPECT_EQ(laminar_k1_scale(p, p.region1_ref_temp_c), 1.0);
  EXPECT_NEAR(laminar_k1_scale(p, 40), std::exp(-p.viscosity_b_k * (1 / 313.15 - 1 / 353.15)), 1e-12);
  auto crawl_s = [](const ClutchModelParams& m, double temp_c) {  // Region 3's crossing, t34 - t23
    const Trace tr = run(m, 1.5, [](double) { return 250e3; }, temp_c);  // Region 1 moves it, not the crossing
    const auto& f = tr.s.back();
    EXPECT_EQ(f.region, 4);
    return f.t34_s - f.t23_s;
  };
  const double hot = crawl_s(p, 80), cold = crawl_s(p, 40);
  EXPECT_GT(cold, 1.2 * hot);
  ClutchModelParams off = p;
  off.laminar_visc_exponent = 0;
  EXPECT_EQ(crawl_s(off, 40), crawl_s(off, 80));
  ClutchModelParams turbulent = p;
  turbulent.k1_fill = turbulent.k1_drain = 0;
  EXPECT_EQ(crawl_s(turbulent, 40), crawl_s(turbulent, 80));
}

// The forecast is the model's own t34 under a held command: the time stepping the same
// state with that command gives, hotter oil sooner (laminar flow), -1 beyond the horizon
// and once at the plates.
TEST(Estimator, TheT34ForecastIsTheModelsOwnUnderAHeldCommand) {
  ClutchModelParams p;
  EstimatorState now = initial_estimator_state(p, 0);
  while (now.region != 3 && now.t_s < 1.0) now = estimator_step(now, 600e3, 80, kDt, p);
  ASSERT_EQ(now.region, 3) << "the piston is in Region 3 at the forecast";
  const double u = 260e3;
  const double f = model_t34_forecast_s(now, u, 80, kDt, 0.5, p);
  EstimatorState s = now;
  while (s.t34_s < 0 && s.t_s < now.t_s + 0.5) s = estimator_step(s, u, 80, kDt, p);
  ASSERT_GT(s.t34_s, now.t_s);
  EXPECT_DOUBLE_EQ(f, s.t34_s);
  EXPECT_LT(model_t34_forecast_s(now, u, 110, kDt, 0.5, p), f);
  EXPECT_GT(model_t34_forecast_s(now, u - 40e3, 80, kDt, 0.5, p), f);  // a lower command, later
  EXPECT_EQ(model_t34_forecast_s(now, u, 80, kDt, 0.5 * (f - now.t_s), p), -1);
  EXPECT_EQ(model_t34_forecast_s(s, u, 80, kDt, 0.5, p), -1);  // at the plates already
}

// The event times are interpolated within the sub-step the piston crossed the level in, so
// they move smoothly with the flow coefficients, which the adapter differentiates. t34 had
// been interpolated over the whole tick although the sub-steps stop at the plates: read up
// to 3/4 of a tick late, in jumps (second difference over a 0.1 % grid of K2 up to 1.1 ms,
// the finite-difference Jacobian's t34 row changing by 2x with its step).
TEST(Estimator, TheEventTimesMoveSmoothlyWithTheFlow) {
  const ClutchModelParams calib;
  auto times = [&](double k2_scale) {
    ClutchModelParams p = calib;
    p.k2_fill *= k2_scale;
    const Trace tr = run(p, 1.2, [](double t) { return t < 0.1 ? 600e3 : t < 0.3 ? 140e3 + 1e5 * t : 160e3 + 9e5 * (t - 0.3); });
    return std::pair{tr.s.back().t23_s, tr.s.back().t34_s};
  };
  double worst23_s = 0, worst34_s = 0;
  auto prev2 = times(0.98), prev = times(0.981);
  for (int i = 2; i <= 40; ++i) {
    const auto now = times(0.98 + 0.001 * i);
    ASSERT_GT(now.second, 0);
    worst23_s = std::max(worst23_s, std::abs(now.first - 2 * prev.first + prev2.first));
    worst34_s = std::max(worst34_s, std::abs(now.second - 2 * prev.second + prev2.second));
    prev2 = prev;
    prev = now;
  }
  std::printf("K2 x 0.98..1.02 in 0.1 %% steps: largest second difference of t23 %.4f ms, of t34 %.4f ms\n", 1e3 * worst23_s,
              1e3 * worst34_s);
  EXPECT_LT(worst23_s, 0.01e-3);
  EXPECT_LT(worst34_s, 0.01e-3);
}
