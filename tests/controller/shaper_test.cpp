// The shaper's learned boost cap (shaper.hpp): the median of the last detected contacts,
// less a lead, and the boost ending there although the model would boost on; the caps at
// other oil temperatures.
#include "clutch_hil/controller/shaper.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "clutch_hil/controller/estimator.hpp"

using namespace clutch_hil::controller;

namespace {
// The calibrated model with both fill-flow coefficients scaled (< 1: a slow model).
ClutchModelParams model_scaled(double k) {
  ClutchModelParams m;
  m.k1_fill *= k;
  m.k2_fill *= k;
  return m;
}

// A fill starting at 0 with the oil at the model's reference temperature (80 degC), where
// the caps' temperature factor is 1 whatever the model.
ShaperState start_at_reference() { return shaper_start(0, 80, ClutchModelParams{}, ShaperParams{}, 0.002); }

// A finished fill whose boost ended at boost_end_s (from its start at 0), by the model's
// lower limit or not (a cap).
ShaperState fill_ended_at(double boost_end_s, bool by_model) {
  ShaperState s = start_at_reference();
  s.stage = ShaperStage::kDone;
  s.boost_end_s = boost_end_s;
  s.model_ended = by_model;
  return s;
}
}  // namespace

TEST(Shaper, TheBoostCapIsTheMedianOfTheLastContactsLessTheLead) {
  const ShaperState fill = fill_ended_at(0.110, true);  // 10 ms or more before every contact below
  ShaperParams p;
  p.boost_cap_crawl_s = 0;  // every shift teaches (the crawl's rule is the next test's)
  p.boost_cap_shifts = 3;
  p.boost_cap_lead_s = 0.004;
  std::vector<double> samples;
  Theta1 th;
  EXPECT_LT(th.boost_cap_s, 0);  // none before a contact is seen
  th = learn_boost_cap(th, samples, fill, -1, ClutchModelParams{}, p);  // not detected: nothing learned
  EXPECT_LT(th.boost_cap_s, 0);
  EXPECT_TRUE(samples.empty());
  th = learn_boost_cap(th, samples, fill, 0.130, ClutchModelParams{}, p);
  EXPECT_NEAR(th.boost_cap_s, 0.126, 1e-12);
  th = learn_boost_cap(th, samples, fill, 0.120, ClutchModelParams{}, p);
  EXPECT_NEAR(th.boost_cap_s, 0.121, 1e-12);  // median of two: their mean
  th = learn_boost_cap(th, samples, fill, 0.200, ClutchModelParams{}, p);  // an outlier does not move the median far
  EXPECT_NEAR(th.boost_cap_s, 0.126, 1e-12);
  th = learn_boost_cap(th, samples, fill, 0.122, ClutchModelParams{}, p);  // the oldest (0.130) leaves the window
  EXPECT_EQ(samples.size(), 3u);
  EXPECT_NEAR(th.boost_cap_s, 0.118, 1e-12);
  // The baseline, or the cap switched off, learns nothing.
  ShaperParams off = p;
  off.learn_boost_cap = false;
  EXPECT_EQ(learn_boost_cap(Theta1{}, samples, fill, 0.1, ClutchModelParams{}, off).boost_cap_s, Theta1{}.boost_cap_s);
}

// A contact the piston crawled to at the stroke pressure after the model ended the boost
// early says little about when the boost would have reached it: it teaches the cap
// nothing, while a cap-ended boost always teaches (so a cap that came early can grow).
TEST(Shaper, AContactCrawledToAfterAModelEndedBoostTeachesTheCapNothing) {
  ShaperParams p;
  p.boost_cap_lead_s = -0.002;
  p.boost_cap_crawl_s = 0.020;
  std::vector<double> samples;
  Theta1 th = learn_boost_cap(Theta1{}, samples, fill_ended_at(0.090, true), 0.160, ClutchModelParams{}, p);  // crawled 70 ms
  EXPECT_LT(th.boost_cap_s, 0);
  EXPECT_TRUE(samples.empty());
  th = learn_boost_cap(th, samples, fill_ended_at(0.110, true), 0.125, ClutchModelParams{}, p);  // 15 ms: a boost's contact
  EXPECT_NEAR(th.boost_cap_s, 0.127, 1e-12);
  th = learn_boost_cap(th, samples, fill_ended_at(0.084, true), 0.198, ClutchModelParams{}, p);  // crawled: the cap stays
  EXPECT_NEAR(th.boost_cap_s, 0.127, 1e-12);
  EXPECT_EQ(samples.size(), 1u);
  th = learn_boost_cap(th, samples, fill_ended_at(0.127, false), 0.187, ClutchModelParams{}, p);  // the cap ended it: teaches
  EXPECT_EQ(samples.size(), 2u);
  EXPECT_NEAR(th.boost_cap_s, 0.5 * (0.125 + 0.187) + 0.002, 1e-12);
  p.boost_cap_crawl_s = 0;  // off: the crawl teaches too
  th = learn_boost_cap(th, samples, fill_ended_at(0.084, true), 0.198, ClutchModelParams{}, p);
  EXPECT_EQ(samples.size(), 3u);
}

// A contact under the first fill's approach teaches the cap as the boost's contact it stands
// for: the travel after the boost reached the chamber, shortened by the model's flow ratio
// of the boost's pressure drop to the approach's.
TEST(Shaper, AContactUnderTheFirstFillsApproachTeachesTheBoostsContact) {
  ShaperParams p;
  p.boost_cap_lead_s = -0.002;
  const ClutchModelParams model;
  // The ratio by hand from (2.9): Q = K1 dP + K2 sqrt(dP) above the stroke pressure.
  const double ps = estimated_stroke_pressure_pa(model);
  const auto q = [&](double dp) { return model.k1_fill * dp + model.k2_fill * std::sqrt(dp); };
  const double r = q(p.boost_pa - ps) / q(p.approach_pa - ps);
  // The estimator's flow law, whose sqrt is regularised below 500 Pa (0.3 % at 90 kPa).
  EXPECT_NEAR(boost_to_approach_flow_ratio(model, p, 80), r, 0.005 * r);
  EXPECT_GT(r, 2.0);
  EXPECT_LT(r, 5.0);
  // Its split decides it, not its scale: K2 alone gives sqrt of the drops' ratio.
  EXPECT_NEAR(boost_to_approach_flow_ratio(model_scaled(0.5), p, 80), boost_to_approach_flow_ratio(model, p, 80), 1e-12);
  ClutchModelParams k2_only = model;
  k2_only.k1_fill = 0;
  EXPECT_NEAR(boost_to_approach_flow_ratio(k2_only, p, 80), std::sqrt((p.boost_pa - ps) / (p.approach_pa - ps)), 0.01);

  ShaperState fill = fill_ended_at(0.110, false);  // the first fill time ended the boost ...
  fill.approach = true;                            // ... and the approach took the piston on
  std::vector<double> samples;
  const double at_chamber = 0.110 + model.delay_s;
  Theta1 th = learn_boost_cap(Theta1{}, samples, fill, 0.137, model, p);
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_NEAR(samples[0], at_chamber + (0.137 - at_chamber) / boost_to_approach_flow_ratio(model, p, 80), 1e-12);
  EXPECT_NEAR(th.boost_cap_s, samples[0] + 0.002, 1e-12);
  // A contact before the boost reached the chamber's end of it is the boost's own.
  samples.clear();
  learn_boost_cap(Theta1{}, samples, fill, 0.113, model, p);
  EXPECT_NEAR(samples[0], 0.113, 1e-12);
  // Not after an overdue stroke stage's approach, nor with the rule off.
  ShaperState overdue = fill;
  overdue.overdue = true;
  samples.clear();
  learn_boost_cap(Theta1{}, samples, overdue, 0.137, model, p);
  EXPECT_NEAR(samples[0], 0.137, 1e-12);
  ShaperParams off = p;
  off.boost_cap_from_approach = false;
  samples.clear();
  learn_boost_cap(Theta1{}, samples, fill, 0.137, model, off);
  EXPECT_NEAR(samples[0], 0.137, 1e-12);
}

TEST(Shaper, TheBoostEndsAtTheCapWhereASlowModelWouldBoostOn) {
  const ClutchModelParams slow = model_scaled(0.5);
  ShaperParams p;
  p.first_boost_cap_s = 0;  // the learned cap alone (the first fill's is the next test's)
  auto boost_time = [&](const Theta1& th) {
    ShaperState s = start_at_reference();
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

// The caps are times at the reference oil temperature: a shift in other oil uses them scaled
// by the model's boost fill time there over that at the reference, and the contact it
// teaches is referred back by the same factor, so hot shifts' early contacts do not end a
// warm shift's boost short of its own (nor a cold one's).
TEST(Shaper, TheBoostCapsFollowTheOilTemperature) {
  const ClutchModelParams model;
  ShaperParams p;
  const double dt = 0.002;
  const double ref = model_boost_contact_s(model, p, 80, dt);
  const double hot = model_boost_contact_s(model, p, 110, dt), cold = model_boost_contact_s(model, p, 50, dt);
  std::printf("model boost contact at 50 / 80 / 110 degC: %.1f / %.1f / %.1f ms\n", cold * 1e3, ref * 1e3, hot * 1e3);
  EXPECT_GT(ref, 0.080);
  EXPECT_LT(ref, 0.160);
  EXPECT_LT(hot, 0.9 * ref);   // thinner oil: K1 (and Region 1) faster
  EXPECT_GT(cold, 1.2 * ref);
  EXPECT_EQ(boost_cap_temperature_scale(model, p, 80, dt), 1.0);
  EXPECT_NEAR(boost_cap_temperature_scale(model, p, 110, dt), hot / ref, 1e-12);
  ShaperParams off = p;
  off.cap_follows_temperature = false;
  EXPECT_EQ(boost_cap_temperature_scale(model, off, 110, dt), 1.0);
  EXPECT_EQ(shaper_start(0, 110, model, off, dt).cap_scale, 1.0);

  // Three hot contacts, each 3 ms after the model's hot boost contact, then a shift at 80:
  // its cap is where three such contacts at 80 would have put it.
  const ShaperState hot_fill = [&] {
    ShaperState s = shaper_start(0, 110, model, p, dt);
    s.stage = ShaperStage::kDone;
    s.boost_end_s = hot;  // the cap ended it (no crawl)
    return s;
  }();
  std::vector<double> samples;
  Theta1 th;
  for (int i = 0; i < 3; ++i) th = learn_boost_cap(th, samples, hot_fill, hot + 0.003, model, p);
  EXPECT_NEAR(samples.back(), (hot + 0.003) * ref / hot, 1e-12);  // referred to 80 degC
  EXPECT_NEAR(th.boost_cap_s, (hot + 0.003) * ref / hot - p.boost_cap_lead_s, 1e-12);
  // Played: the 80 degC shift's boost ends at the referred cap, the 110 degC one's at the
  // cap times its factor (the model here is slowed so that the cap, not it, ends the boost).
  const ClutchModelParams slow = model_scaled(0.5);
  auto boost_end = [&](double temp_c) {
    ShaperState s = shaper_start(0, temp_c, model, p, dt);  // the factor of the calibrated model
    EstimatorState e = initial_estimator_state(slow, 0);
    for (int k = 0; k < 200 && s.stage == ShaperStage::kBoost; ++k) {
      const double cmd = shaper_command(s, e, slow, false, k * dt, dt, th, p);
      e = estimator_step(e, cmd, temp_c, dt, slow);
    }
    return s.boost_end_s;
  };
  EXPECT_NEAR(boost_end(80), th.boost_cap_s, dt + 1e-9);
  EXPECT_NEAR(boost_end(110), th.boost_cap_s * hot / ref, dt + 1e-9);
  // Without the factor the hot contacts would end the 80 degC boost this much sooner:
  EXPECT_GT(th.boost_cap_s - (hot + 0.003 - p.boost_cap_lead_s), 0.015);
}

// Before any contact has been seen, the calibrated first fill time caps the boost, and
// where it (not the model) ended it the stroke stage approaches the contact at the approach
// pressure; once a cap is learned, or where the model ends the boost first, the stroke
// stage is the stroke pressure as before.
TEST(Shaper, TheFirstFillTimeCapsAnUnprovenModelsBoostAndTheApproachFollows) {
  struct Fill {
    double boost_end_s = -1, stroke_min_pa = 1e9, filled_s = -1;
    bool model_ended = false;
  };
  auto fill = [](const ClutchModelParams& m, const Theta1& th, const ShaperParams& p) {
    ShaperState s = start_at_reference();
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
    f.model_ended = s.model_ended;
    return f;
  };
  const ClutchModelParams slow = model_scaled(0.5);
  ShaperParams p;
  p.first_boost_cap_s = 0.115;
  p.approach_pa = 200e3;
  p.approach_fill_s = 0.010;
  p.stroke_max_s = 0;  // the stroke stage waits for t23 (the overdue fill is the next test's)
  const Fill first = fill(slow, Theta1{}, p);
  EXPECT_NEAR(first.boost_end_s, 0.115, 0.0021);
  EXPECT_GE(first.stroke_min_pa, 200e3);  // the approach, not the ~100 kPa stroke pressure
  EXPECT_NEAR(first.filled_s - first.boost_end_s, 0.010, 0.0021);  // and its fill ends by the clock
  EXPECT_FALSE(first.model_ended);
  Theta1 learned;
  learned.boost_cap_s = 0.110;
  const Fill later = fill(slow, learned, p);
  EXPECT_NEAR(later.boost_end_s, 0.110, 0.0021);
  EXPECT_LT(later.stroke_min_pa, 150e3);
  EXPECT_LT(later.filled_s, 0);  // waits for t23 (none in these 200 ms)
  // A fast model ends the boost itself, before the first fill time: no approach.
  const ClutchModelParams fast = model_scaled(2.0);
  const Fill quick = fill(fast, Theta1{}, p);
  EXPECT_LT(quick.boost_end_s, 0.100);
  EXPECT_LT(quick.stroke_min_pa, 150e3);
  EXPECT_TRUE(quick.model_ended);
  // Off (0): the slow model boosts on past the first fill time.
  p.first_boost_cap_s = 0;
  EXPECT_GT(fill(slow, Theta1{}, p).boost_end_s, 0.120);
}

// A stroke stage that waits past stroke_max_s for torque capacity (neither the detected nor
// the modelled t23: the piston left at the stroke pressure on the isolation spring) is
// overdue: the approach pressure follows, and the fill ends by the clock after it.
TEST(Shaper, AnOverdueStrokeStageTakesTheApproachAndEndsByTheClock) {
  const ClutchModelParams slow = model_scaled(0.5);
  ShaperParams p;
  p.approach_pa = 200e3;
  p.approach_fill_s = 0.010;
  p.stroke_max_s = 0.025;
  Theta1 learned;
  learned.boost_cap_s = 0.110;  // ends the boost of this slow model, whose t23 then never comes
  ShaperState s = start_at_reference();
  EstimatorState e = initial_estimator_state(slow, 0);
  const double dt = 0.002;
  double overdue_s = -1, filled_s = -1, cmd_before_pa = 0, cmd_after_pa = 1e9;
  for (int k = 0; k < 150 && s.stage != ShaperStage::kDone; ++k) {
    const double t = k * dt;
    const bool was_overdue = s.overdue;
    const double cmd = shaper_command(s, e, slow, false, t, dt, learned, p);
    if (s.stage == ShaperStage::kStroke && !s.overdue) cmd_before_pa = std::max(cmd_before_pa, cmd);
    if (s.overdue && !was_overdue) overdue_s = t;
    if (s.overdue) cmd_after_pa = std::min(cmd_after_pa, cmd);
    if (s.stage == ShaperStage::kDone) filled_s = t;
    e = estimator_step(e, cmd, 80, dt, slow);
  }
  ASSERT_GE(s.boost_end_s, 0);
  EXPECT_LT(e.t23_s, 0);  // the model's t23 did not end it
  EXPECT_FALSE(s.model_ended);
  EXPECT_TRUE(s.overdue);
  EXPECT_NEAR(overdue_s - s.boost_end_s, 0.025, 0.0021);
  EXPECT_LT(cmd_before_pa, 150e3);   // the stroke pressure until then
  EXPECT_GE(cmd_after_pa, 200e3);    // the approach after
  EXPECT_NEAR(filled_s - overdue_s, 0.010, 0.0021);
  // Without an approach pressure the overdue fill ends by the clock at once.
  ShaperParams no_approach = p;
  no_approach.approach_pa = 0;
  ShaperState a = start_at_reference();
  EstimatorState ea = initial_estimator_state(slow, 0);
  double ended_s = -1;
  for (int k = 0; k < 150 && a.stage != ShaperStage::kDone; ++k) {
    const double cmd = shaper_command(a, ea, slow, false, k * dt, dt, learned, no_approach);
    if (a.stage == ShaperStage::kDone) ended_s = k * dt;
    ea = estimator_step(ea, cmd, 80, dt, slow);
  }
  EXPECT_TRUE(a.overdue);
  EXPECT_NEAR(ended_s - a.boost_end_s, 0.025, 0.0021);
  // Off (0): it waits on.
  p.stroke_max_s = 0;
  ShaperState w = start_at_reference();
  EstimatorState ew = initial_estimator_state(slow, 0);
  for (int k = 0; k < 150; ++k) {
    const double cmd = shaper_command(w, ew, slow, false, k * dt, dt, learned, p);
    ew = estimator_step(ew, cmd, 80, dt, slow);
  }
  EXPECT_EQ(w.stage, ShaperStage::kStroke);
  EXPECT_FALSE(w.overdue);
}
