// The shaper's learned boost cap (shaper.hpp): the median of the last detected contacts,
// less a lead, and the boost ending there although the model would boost on.
#include "clutch_hil/controller/shaper.hpp"

#include <gtest/gtest.h>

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
