// The Region-3 drive's learned margin (closed_loop.hpp, shift_controller.hpp
// learn_region3_drive): a driven shift whose model t34 missed the detected one lowers it, one
// that held raises it slowly, an undriven or aborted shift leaves it, and the configured
// margin bounds it both as the start and as the ceiling; the trust holds in the oil it was
// earned in.
#include "clutch_hil/controller/shift_controller.hpp"

#include <gtest/gtest.h>

#include <limits>

using namespace clutch_hil::controller;

namespace {
ShiftSummary shift(bool driven, double model_minus_detected_t34_s) {
  ShiftSummary m;
  m.t34_s = 0.230;
  m.t34_hat_s = m.t34_s + model_minus_detected_t34_s;
  m.region3_driven = driven;
  return m;
}
}  // namespace

TEST(Region3Drive, StartsAtTheConfiguredMarginWhichAlsoBoundsWhatIsLearned) {
  ClosedLoopParams p;
  p.region3_drive_pa = 100e3;
  Theta1 th;
  EXPECT_EQ(region3_drive_margin_pa(th, p), 100e3);  // nothing learned yet
  th.region3_drive_margin_pa = 60e3;
  EXPECT_EQ(region3_drive_margin_pa(th, p), 60e3);
  p.region3_drive_pa = 40e3;  // a calibrator lowers the bound: it holds over a learned value
  EXPECT_EQ(region3_drive_margin_pa(th, p), 40e3);
  p.region3_drive_pa = 0;  // off
  EXPECT_EQ(region3_drive_margin_pa(th, p), 0);
}

TEST(Region3Drive, AMissLowersTheMarginAHoldRaisesItSlowly) {
  ClosedLoopParams p;
  p.region3_drive_pa = 100e3;
  p.region3_drive_step_down_pa = 15e3;
  p.region3_drive_step_up_pa = 1e3;
  p.region3_drive_trust_s = 0.005;
  Theta1 th;
  th = learn_region3_drive(th, shift(true, 0.009), p);  // driven, model 9 ms late
  EXPECT_EQ(th.region3_drive_margin_pa, 85e3);
  EXPECT_FALSE(th.region3_drive);  // and the next shift is not driven
  th = learn_region3_drive(th, shift(false, 0.001), p);  // undriven, held: trusted again, margin kept
  EXPECT_EQ(th.region3_drive_margin_pa, 85e3);
  EXPECT_TRUE(th.region3_drive);
  th = learn_region3_drive(th, shift(true, -0.004), p);  // driven, held (either side)
  EXPECT_DOUBLE_EQ(th.region3_drive_margin_pa, 86e3);
  EXPECT_TRUE(th.region3_drive);
  for (int i = 0; i < 30; ++i) th = learn_region3_drive(th, shift(true, 0.0), p);
  EXPECT_EQ(th.region3_drive_margin_pa, 100e3);  // never above the configured margin
  for (int i = 0; i < 10; ++i) th = learn_region3_drive(th, shift(true, -0.008), p);
  EXPECT_EQ(th.region3_drive_margin_pa, 0);  // nor below nothing
}

// The trust is where the model put the plates in the last shift's oil: a shift in other oil
// is not driven by it (and teaches the trust in its own oil for the next).
TEST(Region3Drive, TheTrustHoldsInTheOilItWasEarnedIn) {
  ClosedLoopParams p;
  p.region3_drive_oil_band_c = 5;
  ShiftSummary held = shift(false, 0.001);
  held.oil_temp_c = 95;
  Theta1 th = learn_region3_drive(Theta1{}, held, p);
  EXPECT_EQ(th.region3_drive_oil_c, 95);
  EXPECT_TRUE(region3_drive_trusted(th, 95, p));
  EXPECT_TRUE(region3_drive_trusted(th, 99, p));
  EXPECT_FALSE(region3_drive_trusted(th, 80, p));
  EXPECT_FALSE(region3_drive_trusted(th, 110, p));
  p.region3_drive_oil_band_c = 200;  // any oil
  EXPECT_TRUE(region3_drive_trusted(th, 80, p));
  p.region3_drive_oil_band_c = 5;
  // A trust restored from a file that did not keep its oil holds in any oil, as it did.
  th.region3_drive_oil_c = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(region3_drive_trusted(th, 110, p));
  // No trust, no drive, whatever the oil.
  ShiftSummary missed = shift(false, 0.009);
  missed.oil_temp_c = 110;
  th = learn_region3_drive(th, missed, p);
  EXPECT_FALSE(region3_drive_trusted(th, 110, p));
}

TEST(Region3Drive, AnAbortedOrUndetectedShiftTeachesNothingAboutTheMargin) {
  ClosedLoopParams p;
  Theta1 th;
  th.region3_drive_margin_pa = 70e3;
  th.region3_drive = true;
  ShiftSummary aborted = shift(true, 0.020);
  aborted.aborted = true;
  Theta1 n = learn_region3_drive(th, aborted, p);
  EXPECT_EQ(n.region3_drive_margin_pa, 70e3);
  EXPECT_FALSE(n.region3_drive);  // nor is the next one driven
  ShiftSummary no_t34 = shift(true, 0.020);
  no_t34.t34_s = -1;
  n = learn_region3_drive(th, no_t34, p);
  EXPECT_EQ(n.region3_drive_margin_pa, 70e3);
  EXPECT_FALSE(n.region3_drive);
}
