// On a slow ramp of the on-coming VFS command, the piston moves through its stroke
// quasi-statically: chamber pressure must follow the thesis's (2.5), and the piston must
// leave its rest stop at the lower bound (2.6) and reach the plates at the upper bound
// (2.7), within 1 %.
#include <gtest/gtest.h>

#include <cstdio>

#include "plant_test_util.hpp"

using namespace clutch_hil::plant;
using namespace clutch_hil::plant::testing;

TEST(QuasiStatic, SlowRampMatchesStrokePressureBounds) {
  PlantParams p;
  p.sequence.shift_timeout_s = 13.0;
  // 20 kPa/s on the ONC, OFG held applied.
  Profile ramp({{0.0, 0.0, 1.6e6}, {12.0, 240e3, 1.6e6}});
  const ShiftRun r = run_shift(p, ramp, 0.01);
  const ClutchParams& c = p.onc;
  const double lo = stroke_pressure_low_pa(c), hi = stroke_pressure_high_pa(c);
  double p_leave = -1, p_plates = -1, worst_mid = 0;
  int mid_points = 0;
  for (size_t i = 1; i < r.samples.size(); ++i) {
    const Sample& s = r.samples[i];
    if (p_leave < 0 && s.onc_x_m < c.x_max_m - 1e-7) p_leave = r.samples[i - 1].onc_pa;
    if (p_plates < 0 && s.region == 4) p_plates = s.onc_pa;
    if (s.region == 2 || s.region == 3) {
      const double x = s.onc_x_m;
      const double qs = (c.f0_n - c.k_return_npm * x + c.k_iso_npm * std::max(0.0, c.x_free_m - x)) / c.area_m2;  // (2.5)
      worst_mid = std::max(worst_mid, std::abs(s.onc_pa - qs) / qs);
      ++mid_points;
    }
  }
  std::printf("(2.6) %.0f Pa, piston leaves rest at %.0f Pa; (2.7) %.0f Pa, reaches plates at %.0f Pa; worst (2.5) error %.3f %% over %d ticks\n",
              lo, p_leave, hi, p_plates, 100 * worst_mid, mid_points);
  ASSERT_GT(p_leave, 0);
  ASSERT_GT(p_plates, 0);
  EXPECT_NEAR(p_leave, lo, 0.01 * lo);
  EXPECT_NEAR(p_plates, hi, 0.01 * hi);
  EXPECT_GT(mid_points, 1000);
  EXPECT_LT(worst_mid, 0.01);
}
