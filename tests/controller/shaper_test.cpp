// The shaper's learned boost cap (shaper.hpp): the median of the last detected contacts,
// less a lead, and the boost ending there although the model would boost on.
#include "clutch_hil/controller/shaper.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "clutch_hil/controller/estimator.hpp"

using namespace clutch_hil::controller;

TEST(Shaper, TheBoostCapIsTheMedianOfTheLastContactsLessTheLead) {
  ShaperParams p;
  p.boost_cap_shifts = 3;
  p.boost_cap_lead_s = 0.004;
  std::vector<double> samples;
  Theta1 th;
  EXPECT_LT(th.boost_cap_s, 0);  // none before a contact is seen
  th = learn_boost_cap(th, samples, -1, p);  // not detected: nothing learned
  EXPECT_LT(th.boost_cap_s, 0);
  EXPECT_TRUE(samples.empty());
  th = learn_boost_cap(th, samples, 0.130, p);
  EXPECT_NEAR(th.boost_cap_s, 0.126, 1e-12);
  th = learn_boost_cap(th, samples, 0.120, p);
  EXPECT_NEAR(th.boost_cap_s, 0.121, 1e-12);  // median of two: their mean
  th = learn_boost_cap(th, samples, 0.200, p);  // an outlier does not move the median far
  EXPECT_NEAR(th.boost_cap_s, 0.126, 1e-12);
  th = learn_boost_cap(th, samples, 0.122, p);  // the oldest (0.130) leaves the window
  EXPECT_EQ(samples.size(), 3u);
  EXPECT_NEAR(th.boost_cap_s, 0.118, 1e-12);
  // The baseline, or the cap switched off, learns nothing.
  ShaperParams off = p;
  off.learn_boost_cap = false;
  EXPECT_EQ(learn_boost_cap(Theta1{}, samples, 0.1, off).boost_cap_s, Theta1{}.boost_cap_s);
}

TEST(Shaper, TheBoostEndsAtTheCapWhereASlowModelWouldBoostOn) {
  ClutchModelParams slow;
  slow.k1_fill *= 0.5;
  slow.k2_fill *= 0.5;
  ShaperParams p;
  p.first_boost_cap_s = 0;  // the learned cap alone (the first fill's is the next test's)
  auto boost_time = [&](const Theta1& th) {
    ShaperState s = shaper_start(0);
    EstimatorState e = initial_estimator_state(slow, 0);
    const double dt = 0.002;
    for (int k = 0; k < 500 && s.stage == ShaperStage::kBoost; ++k) {
      const double t = k * dt;
      const double cmd = shaper_command(s, e, slow, false, t, dt, th, p);
      e = estimator_step(e, cmd, 80, dt, slow);
    }
    return s.boost_end_s;
  };
  const double uncapped = boost_time(Theta1{});
  Theta1 capped;
  capped.boost_cap_s = 0.110;
  EXPECT_GT(uncapped, 0.120);  // the slow model boosts on (the over-boost)
  EXPECT_NEAR(boost_time(capped), 0.110, 0.0021);
  p.learn_boost_cap = false;
  EXPECT_NEAR(boost_time(capped), uncapped, 1e-12);
}

// Before any contact has been seen, the calibrated first fill time caps the boost, and
// where it (not the model) ended it the stroke stage approaches the contact at the approach
// pressure; once a cap is learned, or where the model ends the boost first, the stroke
// stage is the stroke pressure as before.
TEST(Shaper, TheFirstFillTimeCapsAnUnprovenModelsBoostAndTheApproachFollows) {
  struct Fill {
    double boost_end_s = -1, stroke_min_pa = 1e9, filled_s = -1;
  };
  auto fill = [](const ClutchModelParams& m, const Theta1& th, const ShaperParams& p) {
    ShaperState s = shaper_start(0);
    EstimatorState e = initial_estimator_state(m, 0);
    const double dt = 0.002;
    Fill f;
    for (int k = 0; k < 100; ++k) {  // 200 ms: the model's t23 ends no stage here
      const double t = k * dt;
      const double cmd = shaper_command(s, e, m, false, t, dt, th, p);
      if (s.stage == ShaperStage::kStroke) f.stroke_min_pa = std::min(f.stroke_min_pa, cmd);
      if (s.stage == ShaperStage::kDone && f.filled_s < 0) f.filled_s = t;
      e = estimator_step(e, cmd, 80, dt, m);
    }
    f.boost_end_s = s.boost_end_s;
    return f;
  };
  ClutchModelParams slow;
  slow.k1_fill *= 0.5;
  slow.k2_fill *= 0.5;
  ShaperParams p;
  p.first_boost_cap_s = 0.115;
  p.approach_pa = 200e3;
  p.approach_fill_s = 0.010;
  const Fill first = fill(slow, Theta1{}, p);
  EXPECT_NEAR(first.boost_end_s, 0.115, 0.0021);
  EXPECT_GE(first.stroke_min_pa, 200e3);  // the approach, not the ~100 kPa stroke pressure
  EXPECT_NEAR(first.filled_s - first.boost_end_s, 0.010, 0.0021);  // and its fill ends by the clock
  Theta1 learned;
  learned.boost_cap_s = 0.110;
  const Fill later = fill(slow, learned, p);
  EXPECT_NEAR(later.boost_end_s, 0.110, 0.0021);
  EXPECT_LT(later.stroke_min_pa, 150e3);
  EXPECT_LT(later.filled_s, 0);  // waits for t23 (none in these 200 ms)
  // A fast model ends the boost itself, before the first fill time: no approach.
  ClutchModelParams fast;
  fast.k1_fill *= 2;
  fast.k2_fill *= 2;
  const Fill quick = fill(fast, Theta1{}, p);
  EXPECT_LT(quick.boost_end_s, 0.100);
  EXPECT_LT(quick.stroke_min_pa, 150e3);
  // Off (0): the slow model boosts on past the first fill time.
  p.first_boost_cap_s = 0;
  EXPECT_GT(fill(slow, Theta1{}, p).boost_end_s, 0.120);
}
