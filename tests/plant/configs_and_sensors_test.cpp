// The shipped plant configs (nominal, the eight off-nominal plants of the thesis's
// section 3.3.3, cold oil) load and give sensible shifts; oil temperature lengthens
// Region 1; the sensors measure what they should, with the lag and noise they should.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "clutch_hil/plant/config.hpp"
#include "clutch_hil/plant/sensors.hpp"
#include "plant_test_util.hpp"

using namespace clutch_hil::plant;
using namespace clutch_hil::plant::testing;
namespace fs = std::filesystem;

namespace {
std::string config_dir() { return std::string(CLUTCH_HIL_SOURCE_DIR) + "/plant_rt/config"; }
double region1_s(const ShiftRun& r) {
  for (const Sample& s : r.samples)
    if (s.region >= 2) return s.t_s;
  return -1;
}
}  // namespace

TEST(ShippedConfigs, EveryPlantLoadsAndShifts) {
  std::vector<fs::path> files{config_dir() + "/nominal.toml", config_dir() + "/cold_oil.toml"};
  for (const auto& e : fs::directory_iterator(config_dir() + "/offnominal")) files.push_back(e.path());
  std::sort(files.begin() + 2, files.end());
  ASSERT_EQ(files.size(), 10u);
  const Profile prof = Profile::load(profile_path("baseline.csv"));
  std::printf("%-22s %10s %10s %10s %10s %12s\n", "plant", "region1_s", "t23_s", "t34_s", "shift_s", "P_low..P_high");
  for (const auto& f : files) {
    const PlantParams p = load_plant_config(f.string());
    const ShiftRun r = run_shift(p, prof);
    std::printf("%-22s %10.3f %10.3f %10.3f %10.3f %5.0f..%3.0f kPa\n", f.stem().c_str(), region1_s(r), r.fill_time_s,
                r.truth.t34_s - r.truth.start_s, r.shift_time_s, stroke_pressure_low_pa(p.onc) / 1e3,
                stroke_pressure_high_pa(p.onc) / 1e3);
    EXPECT_GT(r.fill_time_s, 0.05) << f;
    EXPECT_GT(r.shift_time_s, 0.3) << f;
    EXPECT_LT(r.shift_time_s, 1.2) << f;
  }
}

TEST(ShippedConfigs, OffNominalGeometryMovesTheEventsTheRightWay) {
  const Profile prof = Profile::load(profile_path("baseline.csv"));
  const ShiftRun nominal = run_shift(load_plant_config(config_dir() + "/nominal.toml"), prof);
  const ShiftRun long_stroke = run_shift(load_plant_config(config_dir() + "/offnominal/x_max_plus10.toml"), prof);
  const ShiftRun short_stroke = run_shift(load_plant_config(config_dir() + "/offnominal/x_max_minus10.toml"), prof);
  // More stroke volume before the isolation spring engages: torque capacity comes later,
  // and earlier with less.
  EXPECT_GT(long_stroke.fill_time_s, nominal.fill_time_s + 0.02);
  EXPECT_LT(short_stroke.fill_time_s, nominal.fill_time_s - 0.02);
}

TEST(OilTemperature, ColdOilLengthensRegion1) {
  const Profile prof = Profile::load(profile_path("baseline.csv"));
  PlantParams hot, cold;
  cold.oil.temperature_c = 20;
  const double r1_hot = region1_s(run_shift(hot, prof));
  const double r1_cold = region1_s(run_shift(cold, prof));
  std::printf("Region 1 (line fill): %.1f ms at 80 degC, %.1f ms at 20 degC (viscosity x%.1f)\n", r1_hot * 1e3,
              r1_cold * 1e3, viscosity_pas(cold.oil) / viscosity_pas(hot.oil));
  EXPECT_GT(r1_cold, 1.2 * r1_hot);
}

// sequence.oil_temperatures: each repetition at its entry, in turn; the status frame, the truth
// and the physics (the laminar flow, the line fill) all at that repetition's oil.
TEST(OilTemperature, EachRepetitionRunsAtItsScheduledTemperature) {
  const Profile prof = Profile::load(profile_path("baseline.csv"));
  PlantParams p;
  p.sequence.repetitions = 4;
  p.sequence.oil_temperatures_c = {50, 80, 65};
  PlantSim sim(p, 7);
  std::vector<double> sent_c(4, -1);  // the oil while each shift drove
  play_profile(sim, prof, [&] {
    if (sim.phase() != SequencePhase::kDriving) return;
    const double t = sim.params().oil.temperature_c;  // what the status frame sends
    double& seen = sent_c.at(static_cast<size_t>(sim.current_shift().index));
    if (seen >= 0) {
      EXPECT_EQ(seen, t) << "the oil changed within a shift";
    }
    seen = t;
  });
  const auto& shifts = sim.finished_shifts();
  ASSERT_EQ(shifts.size(), 4u);
  const std::vector<double> expected{50, 80, 65, 50};  // the list cycles
  std::vector<double> fill_ms;
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(shifts[i].oil_temperature_c, expected[i]) << i;
    EXPECT_DOUBLE_EQ(sent_c[i], expected[i]) << i;
    fill_ms.push_back((shifts[i].t23_s - shifts[i].start_s) * 1e3);
  }
  std::printf("fill (start to t23) at 50 / 80 / 65 / 50 degC: %.1f / %.1f / %.1f / %.1f ms\n", fill_ms[0], fill_ms[1],
              fill_ms[2], fill_ms[3]);
  // Colder oil flows slower under the same command: a later contact, in the order of the
  // temperatures, and the same at the same temperature (the reset restores the vehicle).
  EXPECT_GT(fill_ms[0], fill_ms[2] + 2.0);
  EXPECT_GT(fill_ms[2], fill_ms[1] + 2.0);
  EXPECT_NEAR(fill_ms[3], fill_ms[0], 1.0);
  // Without a list the sequence keeps oil.temperature.
  PlantParams constant;
  constant.oil.temperature_c = 65;
  EXPECT_DOUBLE_EQ(oil_temperature_of_repetition_c(constant, 3), 65);
}

TEST(SpeedSensor, MeasuresASteadySpeedWithinTheToothError) {
  SensorParams p;
  std::mt19937_64 rng(3);
  SpeedSensorState s = make_speed_sensor(p, rng);
  const double w = 200.0;  // rad/s
  double worst = 0, sum = 0;
  int changes = 0, n = 0;
  double last = 0;
  for (int k = 0; k < 2000; ++k) {
    update_speed_sensor(s, k * 1e-3, (k + 1) * 1e-3, w, w, p, rng);
    if (k > 10) {
      worst = std::max(worst, std::abs(s.measured_radps - w) / w);
      sum += s.measured_radps;
      ++n;
      if (s.measured_radps != last) ++changes;
    }
    last = s.measured_radps;
  }
  // Per-edge error: tooth spacing (0.2 %) and the jitter of two edges 0.52 ms apart
  // (sqrt(2) x 2 us, 0.54 %), so a few per cent at worst; but no bias over the turns.
  EXPECT_TRUE(s.valid);
  EXPECT_LT(worst, 0.03);
  EXPECT_GT(worst, 0.0);  // it is a measurement, not the truth
  EXPECT_NEAR(sum / n, w, 0.001 * w);
  EXPECT_GT(changes, 1500);                     // 60 teeth at 200 rad/s: ~1.9 edges per ms
}

TEST(SpeedSensor, SlowShaftUpdatesOnlyAtEdges) {
  SensorParams p;
  std::mt19937_64 rng(3);
  SpeedSensorState s = make_speed_sensor(p, rng);
  const double w = 5.0;  // rad/s: an edge every ~21 ms
  int changes = 0;
  double last = 0;
  for (int k = 0; k < 1000; ++k) {
    update_speed_sensor(s, k * 1e-3, (k + 1) * 1e-3, w, w, p, rng);
    if (s.measured_radps != last) ++changes;
    last = s.measured_radps;
  }
  EXPECT_GT(changes, 40);
  EXPECT_LT(changes, 52);
}

TEST(TorqueObserver, FollowsTheShaftTorqueWithLagAndNoise) {
  PlantParams p;
  p.sequence.repetitions = 1;
  PlantSim sim(p, 11);
  const Profile prof = Profile::load(profile_path("baseline.csv"));
  std::vector<double> truth, obs;
  bool seen_invalid = false;
  while (!sim.done()) {
    const bool resetting = sim.phase() == SequencePhase::kResetting;
    const auto pt = prof.at(resetting ? 0.0 : sim.time_s() - sim.current_shift().start_s);
    sim.set_command(resetting ? 0.0 : pt.onc_pa, pt.ofg_pa);
    sim.step();
    if (!sim.sensors().observer_valid) seen_invalid = true;
    if (sim.phase() == SequencePhase::kDriving || sim.phase() == SequencePhase::kSettling) {
      truth.push_back(sim.truth().shaft_torque_nm);
      obs.push_back(sim.sensors().observer_torque_nm);
    }
  }
  ASSERT_GT(truth.size(), 500u);
  // Best-matching lag, and the error at that lag.
  double best_rms = 1e9;
  int best_lag = 0;
  for (int lag = 0; lag < 80; ++lag) {
    double se = 0;
    for (size_t i = 100; i + static_cast<size_t>(lag) < truth.size(); ++i) {
      const double d = obs[i + static_cast<size_t>(lag)] - truth[i];
      se += d * d;
    }
    const double rms = std::sqrt(se / static_cast<double>(truth.size() - 100 - static_cast<size_t>(lag)));
    if (rms < best_rms) { best_rms = rms; best_lag = lag; }
  }
  // Bias while the car accelerates in 1st before the shift (the sparse wheel edges are
  // older than the output's: unmatched in time they read as a steady twist rate).
  double bias = 0;
  for (size_t i = 100; i < 400; ++i) bias += obs[i] - truth[i];
  bias /= 300.0;
  std::printf("torque observer: lag %d ms, RMS error %.1f N m at that lag, bias %.1f N m before the shift\n", best_lag,
              best_rms, bias);
  EXPECT_LT(std::abs(bias), 4.0);
  EXPECT_TRUE(seen_invalid);  // invalid right after each reset
  EXPECT_GE(best_lag, 5);     // a real observer lags
  EXPECT_LE(best_lag, 40);
  EXPECT_LT(best_rms, 30.0);  // through a whole shift, torque phase and inertia phase
  EXPECT_GT(best_rms, 1.0);   // and is noisy
}
