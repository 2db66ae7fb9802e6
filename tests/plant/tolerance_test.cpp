// The default integrator tolerances are tight enough: against a run at 100x tighter
// tolerances, the pressure and speed trajectories of a shift differ by under 0.5 % of
// their range.
#include <gtest/gtest.h>

#include <cstdio>

#include "plant_test_util.hpp"

using namespace clutch_hil::plant;
using namespace clutch_hil::plant::testing;

TEST(Tolerance, DefaultRunMatchesA100xTighterRun) {
  PlantParams loose;
  PlantParams tight;
  tight.integrator.rel_tol /= 100;
  tight.integrator.abs_tol_scale /= 100;
  const Profile prof = Profile::load(profile_path("baseline.csv"));
  const ShiftRun a = run_shift(loose, prof, 0.3);
  const ShiftRun b = run_shift(tight, prof, 0.3);
  const size_t n = std::min(a.samples.size(), b.samples.size());
  ASSERT_GT(n, 500u);
  double p_lo = 1e300, p_hi = -1e300, w_lo = 1e300, w_hi = -1e300, dp = 0, dw = 0;
  for (size_t i = 0; i < n; ++i) {
    p_lo = std::min(p_lo, b.samples[i].onc_pa);
    p_hi = std::max(p_hi, b.samples[i].onc_pa);
    w_lo = std::min(w_lo, b.samples[i].turbine_radps);
    w_hi = std::max(w_hi, b.samples[i].turbine_radps);
    dp = std::max(dp, std::abs(a.samples[i].onc_pa - b.samples[i].onc_pa));
    dw = std::max(dw, std::abs(a.samples[i].turbine_radps - b.samples[i].turbine_radps));
  }
  std::printf("pressure: max difference %.1f Pa of a %.0f Pa range (%.3f %%); turbine speed: %.4f rad/s of %.1f rad/s (%.3f %%)\n",
              dp, p_hi - p_lo, 100 * dp / (p_hi - p_lo), dw, w_hi - w_lo, 100 * dw / (w_hi - w_lo));
  EXPECT_LT(dp, 0.005 * (p_hi - p_lo));
  EXPECT_LT(dw, 0.005 * (w_hi - w_lo));
}
