// Clutch friction as the plant's stick/slip modes implement it: a slipping clutch's torque
// has the sign of its slip (it dissipates, T * slip >= 0), whatever the sequence of
// break-aways, tie-ups and re-locks. Played open loop on the real simulator over the
// shipped plants and a spread of hand-over timings: the off-going clutch is released
// early and late against slow and fast on-coming ramps, so it ties up, breaks away in
// both directions and re-sticks on the output shaft's oscillation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "clutch_hil/plant/config.hpp"
#include "plant_test_util.hpp"

using namespace clutch_hil::plant;
using clutch_hil::plant::testing::play_profile;

namespace {

struct FrictionTally {
  long slipping_ticks = 0;
  long against_slip_ticks = 0;
  long mode_switches = 0;
  double worst_nm = 0;  // largest torque seen against its slip
};

// Boost 600 kPa for 100 ms, stroke ramp from 140 kPa at 100 kPa/s; the OFG steps to
// 350 kPa at release_s and vents over 120 ms while the ONC ramps at ramp_kpaps.
Profile handover_profile(double release_s, double ramp_kpaps) {
  const double stroke_kpa = 140 + 100 * (release_s - 0.1);
  return Profile({{0.000, 600e3, 1.6e6},
                  {0.099, 600e3, 1.6e6},
                  {0.100, 140e3, 1.6e6},
                  {release_s - 0.001, stroke_kpa * 1e3, 1.6e6},
                  {release_s, stroke_kpa * 1e3, 350e3},
                  {release_s + 0.060, (stroke_kpa + 6) * 1e3, 175e3},
                  {release_s + 0.120, (stroke_kpa + 50 + 0.06 * ramp_kpaps) * 1e3, 0},
                  {release_s + 1.200, 1.2e6, 0},
                  {2.000, 1.2e6, 0}});
}

void tally(const ClutchOutputs& c, bool slipping, FrictionTally& t) {
  if (!slipping) return;
  ++t.slipping_ticks;
  // A tick that ends just past a zero crossing may see a few rad/s and N m of each sign.
  if (std::abs(c.slip_radps) > 0.5 && std::abs(c.torque_nm) > 0.5 && c.torque_nm * c.slip_radps < 0) {
    ++t.against_slip_ticks;
    t.worst_nm = std::max(t.worst_nm, std::abs(c.torque_nm));
  }
}

FrictionTally run(PlantParams p, const Profile& profile) {
  p.sequence.repetitions = 2;
  PlantSim sim(p, 7);
  FrictionTally t;
  play_profile(sim, profile, [&] {
    const Outputs o = sim.truth();
    tally(o.onc, sim.modes().onc == FrictionMode::kSlip, t);
    tally(o.ofg, sim.modes().ofg == FrictionMode::kSlip, t);
  });
  t.mode_switches = sim.mode_switches();
  return t;
}

}  // namespace

TEST(Friction, ASlippingClutchNeverTransmitsTorqueAgainstItsSlip) {
  const std::string dir = std::string(CLUTCH_HIL_SOURCE_DIR) + "/plant_rt/config";
  std::vector<std::string> configs{dir + "/nominal.toml"};
  for (const auto& e : std::filesystem::directory_iterator(dir + "/offnominal")) configs.push_back(e.path().string());
  ASSERT_EQ(configs.size(), 9u);
  long runs = 0, slipping = 0, switches = 0;
  for (const std::string& c : configs) {
    const PlantParams p = load_plant_config(c);
    for (double ramp : {630.0, 900.0, 1260.0}) {
      for (double release : {0.20, 0.24, 0.28, 0.32}) {
        const FrictionTally t = run(p, handover_profile(release, ramp));
        ++runs;
        slipping += t.slipping_ticks;
        switches += t.mode_switches;
        EXPECT_EQ(t.against_slip_ticks, 0) << c << ", OFG release " << release << " s, ONC ramp " << ramp
                                           << " kPa/s: up to " << t.worst_nm << " N m against the slip";
      }
    }
  }
  std::printf("%ld runs of 2 shifts: %ld slipping clutch-ticks, %ld mode switches, none against the slip\n", runs,
              slipping, switches);
  EXPECT_GT(switches, 4 * runs);  // the hand-overs did stick and slip
}
