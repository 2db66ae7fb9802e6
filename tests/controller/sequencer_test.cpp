// The sequencer's safe state: a shift in progress is abandoned, 1st gear held (off-going
// clutch applied at line pressure, on-coming released), and the reason named, when its
// inputs go stale or corrupt frames arrive in a burst.
#include "clutch_hil/controller/shift_controller.hpp"

#include <gtest/gtest.h>

using namespace clutch_hil::controller;

namespace {
ControllerInputs cruising(double t) {
  ControllerInputs in;
  in.t_s = t;
  in.speeds_fresh = in.observer_fresh = in.engine_fresh = in.status_fresh = true;
  in.observer_valid = true;
  in.output_radps = 60;  // 6.2 m/s: above the 25 % shift speed
  in.turbine_radps = 240;
  in.engine_radps = 250;
  in.engine_torque_nm = 80;
  in.pedal = 0.25;
  in.observer_torque_nm = 200;
  in.gear_engaged = 1;
  return in;
}

ControllerState started(const ControllerParams& p, double& t) {
  ControllerState s = initial_controller_state(p, 0);
  for (t = 0; t < 0.02; t += p.dt_s) controller_step(s, cruising(t), p);
  return s;
}
}  // namespace

TEST(Sequencer, StartsTheUpshiftAboveTheScheduledSpeed) {
  ControllerParams p;
  double t = 0;
  ControllerState s = started(p, t);
  EXPECT_EQ(s.phase, Phase::kBoost);
  const auto out = controller_step(s, cruising(t), p);
  EXPECT_DOUBLE_EQ(out.onc_pa, p.shaper.boost_pa);
  EXPECT_DOUBLE_EQ(out.ofg_pa, p.line_pa);
}

TEST(Sequencer, StaleSpeedsAbortToTheSafeState) {
  ControllerParams p;
  double t = 0;
  ControllerState s = started(p, t);
  ControllerInputs in = cruising(t);
  in.speeds_fresh = false;
  const auto out = controller_step(s, in, p);
  EXPECT_EQ(out.phase, Phase::kAborted);
  EXPECT_EQ(out.onc_pa, 0.0);
  EXPECT_EQ(out.ofg_pa, p.line_pa);
  EXPECT_TRUE(out.faults & fault::kSpeedsStale);
  ASSERT_TRUE(s.summary_ready);
  EXPECT_TRUE(s.current.aborted);
  EXPECT_EQ(s.current.abort_reason, "stale or missing TCM_Speeds");
  // It stays safe until the bench resets, then may shift again.
  EXPECT_EQ(controller_step(s, cruising(t + 0.002), p).phase, Phase::kAborted);
  ControllerInputs reset = cruising(t + 0.004);
  reset.sequence_reset = true;
  EXPECT_EQ(controller_step(s, reset, p).phase, Phase::kIdle);
}

TEST(Sequencer, MissingObserverOrEngineOrCorruptBurstAbortsWithItsReason) {
  ControllerParams p;
  const struct {
    void (*spoil)(ControllerInputs&);
    const char* reason;
  } cases[] = {
      {[](ControllerInputs& in) { in.observer_fresh = false; }, "stale or missing TCM_TorqueObs"},
      {[](ControllerInputs& in) { in.engine_fresh = false; }, "stale or missing ECM_Engine"},
      {[](ControllerInputs& in) { in.corrupt_frames = 50; }, "burst of corrupt frames"},
      {[](ControllerInputs& in) { in.observer_valid = false; }, "torque observer not valid"},
  };
  for (const auto& c : cases) {
    double t = 0;
    ControllerState s = started(p, t);
    ControllerInputs in = cruising(t);
    c.spoil(in);
    const auto out = controller_step(s, in, p);
    EXPECT_EQ(out.phase, Phase::kAborted) << c.reason;
    EXPECT_EQ(s.current.abort_reason, c.reason);
    EXPECT_EQ(out.ofg_pa, p.line_pa);
  }
}

TEST(Sequencer, NoShiftWithoutFreshInputs) {
  ControllerParams p;
  ControllerState s = initial_controller_state(p, 0);
  ControllerInputs in = cruising(0);
  in.observer_valid = false;
  for (double t = 0; t < 0.1; t += p.dt_s) {
    in.t_s = t;
    EXPECT_EQ(controller_step(s, in, p).phase, Phase::kIdle);
  }
}

// The watchdog calls the controller while no plant period arrives: at a time already
// seen nothing advances (so a replayed log gives the same trace), but stale inputs
// still abandon the shift.
TEST(Sequencer, ACallWithoutNewTimeOnlyJudgesTheInputs) {
  ControllerParams p;
  double t = 0;
  ControllerState s = started(p, t);
  controller_step(s, cruising(t), p);
  const EstimatorState est = s.est;
  const size_t cmds = s.current.onc_cmd_pa.size();
  EXPECT_EQ(controller_step(s, cruising(t), p).phase, Phase::kBoost);
  EXPECT_EQ(s.est.x_m, est.x_m);
  EXPECT_EQ(s.est.region1_elapsed_s, est.region1_elapsed_s);
  EXPECT_EQ(s.current.onc_cmd_pa.size(), cmds);
  ControllerInputs stale = cruising(t);
  stale.observer_fresh = false;
  const auto out = controller_step(s, stale, p);
  EXPECT_EQ(out.phase, Phase::kAborted);
  EXPECT_EQ(out.onc_pa, 0.0);
  EXPECT_EQ(s.current.abort_reason, "stale or missing TCM_TorqueObs");
}
