// The Region-3 drive's adaptive table over the oil (closed_loop.hpp, shift_controller.hpp
// learn_region3_drive): in each oil's cell a driven shift whose model t34 came more than the
// trust after the detected one lowers the margin, one that held raises it slowly, one read
// after the model's and an undriven or aborted shift leave it, and the configured margin
// bounds it both as the start and as the ceiling; the trust holds in the oil it was earned
// in, and each oil keeps its own.
#include "clutch_hil/controller/shift_controller.hpp"

#include <gtest/gtest.h>

#include <limits>

using namespace clutch_hil::controller;

namespace {
ShiftSummary shift(bool driven, double model_minus_detected_t34_s, double oil_c = 80) {
  ShiftSummary m;
  m.t34_s = 0.230;
  m.t34_hat_s = m.t34_s + model_minus_detected_t34_s;
  m.region3_driven = driven;
  m.oil_temp_c = oil_c;
  return m;
}
// The margin's steps as calibrated: 100 kPa to start, 15 down, 1 up, a 5 ms trust.
ClosedLoopParams stepping() {
  ClosedLoopParams p;
  p.region3_drive_pa = 100e3;
  p.region3_drive_step_down_pa = 15e3;
  p.region3_drive_step_up_pa = 1e3;
  p.region3_drive_trust_s = 0.005;
  p.region3_drive_confirm = 1;  // every early miss steps down (the confirmation has its own test)
  return p;
}
}  // namespace

TEST(Region3Drive, StartsAtTheConfiguredMarginWhichAlsoBoundsWhatIsLearned) {
  ClosedLoopParams p;
  p.region3_drive_pa = 100e3;
  Theta1 th;
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 100e3);  // nothing learned yet
  th.region3_drive_cells = {{80.0, true, 60e3}};
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 60e3);
  EXPECT_EQ(region3_drive_margin_pa(th, 100, p), 100e3);  // nothing learned in that oil
  p.region3_drive_pa = 40e3;  // a calibrator lowers the bound: it holds over a learned value
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 40e3);
  p.region3_drive_pa = 0;  // off
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 0);
}

TEST(Region3Drive, AMissLowersTheMarginAHoldRaisesItSlowly) {
  const ClosedLoopParams p = stepping();
  Theta1 th;
  th = learn_region3_drive(th, shift(true, 0.009), p);  // driven, model 9 ms late
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 85e3);
  EXPECT_FALSE(region3_drive_trusted(th, 80, p));  // and the next shift is not driven
  th = learn_region3_drive(th, shift(false, 0.001), p);  // undriven, held: trusted again, margin kept
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 85e3);
  EXPECT_TRUE(region3_drive_trusted(th, 80, p));
  th = learn_region3_drive(th, shift(true, -0.004), p);  // driven, held (either side)
  EXPECT_DOUBLE_EQ(region3_drive_margin_pa(th, 80, p), 86e3);
  EXPECT_TRUE(region3_drive_trusted(th, 80, p));
  for (int i = 0; i < 30; ++i) th = learn_region3_drive(th, shift(true, 0.0), p);
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 100e3);  // never above the configured margin
  for (int i = 0; i < 10; ++i) th = learn_region3_drive(th, shift(true, 0.008), p);
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 0);  // nor below nothing
  EXPECT_EQ(th.region3_drive_cells.size(), 1u);  // one oil, one cell
}

// A t34 read after the model's on a driven shift is no sign of too hard a drive: it is a
// slower piston or a tie-up (the off-going clutch still holding at the plates, t34 read at
// its late breakaway), and lowering the margin on such reads bred tie-ups on x_free -10 %
// (learn_region3_drive says what was measured). The trust goes (the next shift is not
// driven); the margin stays. A model that never reached the plates still lowers it.
TEST(Region3Drive, AT34ReadAfterTheModelsLeavesTheMarginAndTakesTheTrust) {
  const ClosedLoopParams p = stepping();
  Theta1 th;
  th = learn_region3_drive(th, shift(true, 0.009), p);  // model late: the drive beat it
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 85e3);
  th = learn_region3_drive(th, shift(true, -0.010), p);  // model early: read late, tie-up or slow
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 85e3);
  EXPECT_FALSE(region3_drive_trusted(th, 80, p));
  ShiftSummary no_model = shift(true, 0.0);
  no_model.t34_hat_s = -1;  // the model never reached the plates the clutch did
  th = learn_region3_drive(th, no_model, p);
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 70e3);
  EXPECT_FALSE(region3_drive_trusted(th, 80, p));
}

// At the default confirmation an early miss lowers the margin only when the cell's driven
// shift before it missed early too: a lone early read (the breakaway's noise, mostly, at
// 25 % pedal) takes the trust for a shift but not the margin, which it took 15 shifts of
// step-ups to win back. A held shift, a late read or an undriven shift between two early
// misses leaves them apart; the count is kept per oil.
TEST(Region3Drive, TheMarginStepsDownOnlyOnEarlyMissesInARow) {
  ClosedLoopParams p = stepping();
  p.region3_drive_confirm = 2;
  Theta1 th;
  th = learn_region3_drive(th, shift(true, 0.009), p);  // early, the first
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 100e3);
  EXPECT_FALSE(region3_drive_trusted(th, 80, p));  // the trust goes at once, as before
  EXPECT_EQ(th.region3_drive_cells.back().early_misses, 1);
  th = learn_region3_drive(th, shift(false, 0.001), p);  // undriven, held: the count stays
  EXPECT_EQ(th.region3_drive_cells.back().early_misses, 1);
  th = learn_region3_drive(th, shift(true, 0.012), p);  // early again, in a row
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 85e3);
  EXPECT_EQ(th.region3_drive_cells.back().early_misses, 0);  // counting again from the step
  th = learn_region3_drive(th, shift(true, 0.009), p);
  th = learn_region3_drive(th, shift(true, 0.0), p);  // held between: apart
  EXPECT_EQ(th.region3_drive_cells.back().early_misses, 0);
  th = learn_region3_drive(th, shift(true, 0.009), p);
  th = learn_region3_drive(th, shift(true, -0.010), p);  // read late between: apart too
  th = learn_region3_drive(th, shift(true, 0.009), p);
  EXPECT_DOUBLE_EQ(region3_drive_margin_pa(th, 80, p), 86e3);
  // Another oil's early miss is its own cell's.
  th = learn_region3_drive(th, shift(true, 0.009, 110), p);
  ASSERT_EQ(th.region3_drive_cells.size(), 2u);
  EXPECT_DOUBLE_EQ(region3_drive_margin_pa(th, 80, p), 86e3);
  th = learn_region3_drive(th, shift(true, 0.009, 80), p);  // 80's second in a row
  EXPECT_DOUBLE_EQ(region3_drive_margin_pa(th, 80, p), 71e3);
  EXPECT_DOUBLE_EQ(region3_drive_margin_pa(th, 110, p), 86e3);
}

// The trust is where the model put the plates in that oil: a shift in other oil is not
// driven by it, and teaches its own oil's cell. With the oil at 80 / 95 / 110 degC in turn,
// each oil's trust and margin are its own.
TEST(Region3Drive, EachOilKeepsItsOwnTrustAndMargin) {
  ClosedLoopParams p;
  p.region3_drive_pa = 100e3;
  p.region3_drive_oil_band_c = 5;
  p.region3_drive_confirm = 1;  // a miss steps down at once: the cells are what is tested
  Theta1 th = learn_region3_drive(Theta1{}, shift(false, 0.001, 95), p);
  EXPECT_TRUE(region3_drive_trusted(th, 95, p));
  EXPECT_TRUE(region3_drive_trusted(th, 99, p));
  EXPECT_FALSE(region3_drive_trusted(th, 80, p));
  EXPECT_FALSE(region3_drive_trusted(th, 110, p));
  // A miss at 110 and a driven miss at 80 do not touch 95's cell.
  th = learn_region3_drive(th, shift(false, 0.009, 110), p);
  th = learn_region3_drive(th, shift(true, 0.009, 80), p);
  ASSERT_EQ(th.region3_drive_cells.size(), 3u);
  EXPECT_TRUE(region3_drive_trusted(th, 95, p));
  EXPECT_FALSE(region3_drive_trusted(th, 110, p));
  EXPECT_FALSE(region3_drive_trusted(th, 80, p));
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 100e3 - 15e3);
  EXPECT_EQ(region3_drive_margin_pa(th, 95, p), 100e3);
  // A new oil's cell starts untrusted with the nearest oil's margin (Region 3's length is
  // the same in any oil).
  th = learn_region3_drive(th, shift(false, 0.009, 72), p);
  ASSERT_EQ(th.region3_drive_cells.size(), 4u);
  EXPECT_EQ(th.region3_drive_cells.back().oil_c, 72);
  EXPECT_FALSE(region3_drive_trusted(th, 72, p));
  EXPECT_EQ(region3_drive_margin_pa(th, 72, p), 85e3);
  // A shift within the band of two cells teaches the nearer, which moves to its oil; the
  // other, now within the band of it, is dropped (the newer says it for that oil).
  th = learn_region3_drive(th, shift(false, 0.001, 77), p);  // 80's cell (3 away), not 72's (5)
  ASSERT_EQ(th.region3_drive_cells.size(), 3u);
  EXPECT_EQ(th.region3_drive_cells.back().oil_c, 77);
  EXPECT_TRUE(region3_drive_trusted(th, 77, p));
  EXPECT_EQ(region3_drive_margin_pa(th, 77, p), 85e3);
  EXPECT_TRUE(region3_drive_trusted(th, 73, p));  // 77's cell answers for 72's oil now
  p.region3_drive_oil_band_c = 200;  // any oil: the nearest cell answers
  EXPECT_TRUE(region3_drive_trusted(th, 60, p));
}

// A cell read from a file that did not keep its oil answers for any oil, as it did, until
// a shift teaches it (then it is that shift's oil's).
TEST(Region3Drive, ACellWithoutItsOilAnswersForAnyOilUntilTaught) {
  ClosedLoopParams p;
  p.region3_drive_pa = 100e3;
  Theta1 th;
  th.region3_drive_cells = {{std::numeric_limits<double>::quiet_NaN(), true, 70e3}};
  EXPECT_TRUE(region3_drive_trusted(th, 110, p));
  EXPECT_EQ(region3_drive_margin_pa(th, 40, p), 70e3);
  th = learn_region3_drive(th, shift(false, 0.009, 110), p);
  ASSERT_EQ(th.region3_drive_cells.size(), 1u);
  EXPECT_EQ(th.region3_drive_cells[0].oil_c, 110);
  EXPECT_FALSE(region3_drive_trusted(th, 110, p));
  EXPECT_EQ(region3_drive_margin_pa(th, 110, p), 70e3);
  EXPECT_EQ(region3_drive_margin_pa(th, 80, p), 100e3);  // elsewhere nothing is known now
}

// The table is bounded: beyond kRegion3DriveCells oils the least recently taught goes.
TEST(Region3Drive, TheTableForgetsTheLeastRecentlyTaughtOil) {
  ClosedLoopParams p;
  p.region3_drive_oil_band_c = 1;
  p.region3_drive_cell_c = 1;
  Theta1 th;
  for (size_t i = 0; i <= kRegion3DriveCells; ++i) th = learn_region3_drive(th, shift(false, 0.001, 2.0 * i), p);
  EXPECT_EQ(th.region3_drive_cells.size(), kRegion3DriveCells);
  EXPECT_FALSE(region3_drive_trusted(th, 0, p));
  EXPECT_TRUE(region3_drive_trusted(th, 2, p));
  EXPECT_TRUE(region3_drive_trusted(th, 2.0 * kRegion3DriveCells, p));
}

TEST(Region3Drive, AnAbortedOrUndetectedShiftTeachesNothingAboutTheMargin) {
  ClosedLoopParams p;
  Theta1 th;
  th.region3_drive_cells = {{80.0, true, 70e3}};
  ShiftSummary aborted = shift(true, 0.020);
  aborted.aborted = true;
  Theta1 n = learn_region3_drive(th, aborted, p);
  EXPECT_EQ(region3_drive_margin_pa(n, 80, p), 70e3);
  EXPECT_FALSE(region3_drive_trusted(n, 80, p));  // nor is the next one driven
  ShiftSummary no_t34 = shift(true, 0.020);
  no_t34.t34_s = -1;
  n = learn_region3_drive(th, no_t34, p);
  EXPECT_EQ(region3_drive_margin_pa(n, 80, p), 70e3);
  EXPECT_FALSE(region3_drive_trusted(n, 80, p));
}

// With cells as wide as any oil range the table is one cell following the last shift's
// oil: the trust is the last shift's, within the band of its oil, and the margin is one for
// all oils (the drive as it was before session 15).
TEST(Region3Drive, OneWideCellIsTheLastShiftsTrust) {
  ClosedLoopParams p;
  p.region3_drive_pa = 100e3;
  p.region3_drive_oil_band_c = 5;
  p.region3_drive_confirm = 1;
  p.region3_drive_cell_c = 200;
  Theta1 th = learn_region3_drive(Theta1{}, shift(true, 0.009, 80), p);  // a driven miss at 80
  th = learn_region3_drive(th, shift(false, 0.001, 95), p);             // held at 95
  ASSERT_EQ(th.region3_drive_cells.size(), 1u);
  EXPECT_TRUE(region3_drive_trusted(th, 95, p));
  EXPECT_FALSE(region3_drive_trusted(th, 80, p));  // 80's own shift is forgotten
  EXPECT_EQ(region3_drive_margin_pa(th, 95, p), 85e3);  // the one margin, learned at 80
  th = learn_region3_drive(th, shift(false, 0.009, 110), p);
  EXPECT_FALSE(region3_drive_trusted(th, 95, p));
  EXPECT_FALSE(region3_drive_trusted(th, 110, p));
}
