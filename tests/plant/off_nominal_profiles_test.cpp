// The thesis's off-nominal command profiles (section 2.5), played open loop on the real
// plant, must show the symptoms the thesis describes. Asserted on figures, which are
// printed for the record.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>

#include "plant_test_util.hpp"

using namespace clutch_hil::plant;
using namespace clutch_hil::plant::testing;

namespace {
std::map<std::string, ShiftRun>& runs() {
  static std::map<std::string, ShiftRun> r = [] {
    std::map<std::string, ShiftRun> m;
    for (const char* n : {"baseline", "over_boost", "under_boost", "over_stroke", "under_stroke", "over_boost_under_stroke"}) {
      m[n] = run_shift(PlantParams{}, Profile::load(profile_path(std::string(n) + ".csv")));
      const ShiftRun& s = m[n];
      std::printf("%-24s fill(t23) %.3f s  t34 %.3f s  shift %.3f s  disturbance %5.0f Nm  peak %5.0f Nm  flare %5.1f rad/s  cap50 %.3f s  cap rate %6.0f Nm/s  switches %ld\n",
                  n, s.fill_time_s, s.truth.t34_s - s.truth.start_s, s.shift_time_s, s.disturbance_nm, s.peak_torque_nm,
                  s.flare_radps, s.capacity_50nm_s, s.capacity_rate_nmps, s.mode_switches);
    }
    return m;
  }();
  return r;
}
}  // namespace

TEST(OffNominalProfiles, BaselineIsAReasonableShift) {
  const ShiftRun& b = runs()["baseline"];
  EXPECT_GT(b.fill_time_s, 0.10);
  EXPECT_LT(b.fill_time_s, 0.30);   // command to torque capacity: 100..300 ms
  EXPECT_GT(b.shift_time_s, 0.40);
  EXPECT_LT(b.shift_time_s, 0.90);  // power-on upshift: 400..900 ms
  EXPECT_LT(b.flare_radps, 2.0);
  EXPECT_LE(b.mode_switches, 10);   // no chatter
}

TEST(OffNominalProfiles, OverBoostGivesALargeTorqueDisturbance) {
  EXPECT_GT(runs()["over_boost"].disturbance_nm, 3.0 * runs()["baseline"].disturbance_nm);
  EXPECT_GT(runs()["over_boost_under_stroke"].disturbance_nm, 3.0 * runs()["baseline"].disturbance_nm);
}

TEST(OffNominalProfiles, UnderStrokeGivesALongerShiftAndTurbineFlare) {
  EXPECT_GT(runs()["under_stroke"].shift_time_s, runs()["baseline"].shift_time_s + 0.04);
  EXPECT_GT(runs()["under_stroke"].flare_radps, runs()["baseline"].flare_radps + 5.0);
}

TEST(OffNominalProfiles, UnderBoostGivesALongerFill) {
  EXPECT_GT(runs()["under_boost"].fill_time_s, runs()["baseline"].fill_time_s + 0.08);
}

TEST(OffNominalProfiles, OverStrokeGivesAnEarlyAbruptTorqueRise) {
  EXPECT_LT(runs()["over_stroke"].capacity_50nm_s, runs()["baseline"].capacity_50nm_s - 0.03);
  EXPECT_GT(runs()["over_stroke"].capacity_rate_nmps, 1.3 * runs()["baseline"].capacity_rate_nmps);
}

// The off-going clutch's breakaway (ShiftTruth::ofg_release_s) is its slip into the speed
// change, the turbine falling below its 1st-gear speed, not a flare before it: under-stroked,
// the on-coming clutch cannot take the torque when the off-going one is released, and the
// turbine first runs up past its 1st-gear speed.
TEST(OffNominalProfiles, TheBreakawayIsTheSpeedChangesNotTheFlaresSlip) {
  const PlantParams p;
  for (const char* n : {"baseline", "under_stroke"}) {
    const ShiftRun& s = runs()[n];
    ASSERT_GE(s.truth.ofg_release_s, 0) << n;
    ASSERT_GE(s.truth.ofg_first_slip_s, 0) << n;
    const double release_s = s.truth.ofg_release_s - s.truth.start_s;
    // Up to the breakaway the turbine is not below its 1st-gear speed; 10 ms after, it is.
    double before_min_radps = 1e9, after_radps = 0;
    for (const Sample& x : s.samples) {
      const double slip = x.turbine_radps - p.driveline.ratio_1 * x.output_radps;
      if (x.t_s < release_s) before_min_radps = std::min(before_min_radps, slip);
      if (after_radps == 0 && x.t_s >= release_s + 0.010) after_radps = slip;
    }
    std::printf("%-12s first slip %.3f s, breakaway %.3f s, slip before it >= %+.2f rad/s, 10 ms after %+.2f\n", n,
                s.truth.ofg_first_slip_s - s.truth.start_s, release_s, before_min_radps, after_radps);
    EXPECT_GT(before_min_radps, -0.5) << n;
    EXPECT_LT(after_radps, -1.0) << n;
  }
  EXPECT_EQ(runs()["baseline"].truth.ofg_first_slip_s, runs()["baseline"].truth.ofg_release_s);
  EXPECT_LT(runs()["under_stroke"].truth.ofg_first_slip_s, runs()["under_stroke"].truth.ofg_release_s - 0.02);
}
