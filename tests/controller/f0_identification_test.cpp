// F0 from the inertia phase's momentum (f0_identification.hpp), on a driveline simulated
// here independently of the controller: the output side and the vehicle joined by a
// compliant shaft, integrated at a fine step, the clutch at the plates slipping with the
// calibrated friction curve, speeds measured with noise at the control period.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "clutch_hil/controller/f0_identification.hpp"

using namespace clutch_hil::controller;

namespace {

struct Truth {
  double f0_n = 1012;
  double road_load_nm = 450;     // at the wheels
  double ofg_torque_nm = 0;      // an off-going clutch still dragging (signed as the plant's: x r1 at the output)
};

// One inertia phase: pressure ramps 300 -> 395 kPa over 0.25 s while the slip falls from 90
// to 5 rad/s; the controller's samples every 2 ms.
InertiaPhaseSamples simulate(const Truth& tr, const DrivelineCalibration& d, const ClutchTorqueMap& map, double speed_noise,
                             uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, 1);
  const double k_shaft = 1200, c_shaft = 8;
  double w_w = 30, w_o = d.final_drive * w_w, theta = 0;
  // The shaft starts twisted by what it carries (a steady state of the same load).
  theta = tr.road_load_nm / d.final_drive / k_shaft;
  InertiaPhaseSamples s;
  s.road_load_nm = tr.road_load_nm;
  s.road_load_known = true;
  const double h = 1e-5, period = 0.002, duration = 0.25;
  double next_sample = 0;
  for (double t = 0; t < duration; t += h) {
    const double frac = t / duration;
    const double p = 300e3 + 95e3 * frac;
    const double slip = 90 - 85 * frac;
    const double m = map.mu_at(slip) / map.mu;
    const double tc = m * map.mu * map.radius_m * map.faces * (p * map.area_m2 - tr.f0_n);
    if (t >= next_sample) {
      s.t_s.push_back(t);
      s.output_radps.push_back(w_o + speed_noise * n(rng));
      s.wheel_radps.push_back(w_w + 0.4 * speed_noise * n(rng));
      s.pressure_pa.push_back(p);
      s.mu_ratio.push_back(m);
      next_sample += period;
    }
    const double ts = k_shaft * theta + c_shaft * (w_o - d.final_drive * w_w);
    const double dwo = (d.ratio_2 * tc + d.ratio_1 * tr.ofg_torque_nm - ts) / d.output_inertia_kgm2;
    const double dww = (d.final_drive * ts - tr.road_load_nm) / d.vehicle_inertia_kgm2;
    theta += h * (w_o - d.final_drive * w_w);
    w_o += h * dwo;
    w_w += h * dww;
  }
  return s;
}

}  // namespace

TEST(F0Identification, FindsF0FromTheMomentumOfTheOutputSideAndTheVehicle) {
  const DrivelineCalibration d;
  const ClutchTorqueMap map;
  const F0IdentificationParams p;
  for (double f0 : {830.0, 920.0, 1012.0}) {
    Truth tr;
    tr.f0_n = f0;
    const F0Fit exact = identify_f0(simulate(tr, d, map, 0.0, 1), d, map, p);
    ASSERT_TRUE(exact.ok) << exact.why;
    EXPECT_NEAR(exact.f0_n, f0, 0.003 * f0);
    EXPECT_GT(exact.clutch_torque_nm, 80);
    // White noise as the controller's measurement model has it (output 0.1, wheel 0.04
    // rad/s per sample): one inertia phase gives F0 within a few per cent, the adapter's
    // average over shifts within one.
    double sum = 0, sum2 = 0;
    const int phases = 20;
    for (uint64_t seed = 1; seed <= phases; ++seed) {
      const F0Fit f = identify_f0(simulate(tr, d, map, 0.1, seed), d, map, p);
      ASSERT_TRUE(f.ok) << f.why;
      sum += f.f0_n - f0;
      sum2 += (f.f0_n - f0) * (f.f0_n - f0);
    }
    const double mean = sum / phases, rms = std::sqrt(sum2 / phases);
    std::printf("F0 %.0f N: exact %.1f N; %d noisy phases: rms error %.2f %%, mean %.2f %%\n", f0, exact.f0_n, phases,
                100 * rms / f0, 100 * mean / f0);
    EXPECT_LT(rms, 0.035 * f0);
    EXPECT_LT(std::abs(mean), 0.012 * f0);
  }
}

TEST(F0Identification, AClutchStillDraggingOrAWrongVehicleInertiaMovesItAsTheHeaderSays) {
  // The header's sensitivities: 1 N m of unexplained clutch torque moves F0 by
  // 1 / (mu(slip) R N), the friction at this phase's slip; 1 % of vehicle inertia ~ 1 %
  // of F0. Both would show here if the momentum sum were wrong.
  const DrivelineCalibration d;
  const ClutchTorqueMap map;
  const F0IdentificationParams p;
  Truth tr;
  const InertiaPhaseSamples s = simulate(tr, d, map, 0.0, 1);
  const double base = identify_f0(s, d, map, p).f0_n;
  double m_mean = 0;
  for (double m : s.mu_ratio) m_mean += m / static_cast<double>(s.mu_ratio.size());
  tr.ofg_torque_nm = -1.0;  // an off-going clutch pulling back 1 N m (x r1 at the output)
  const double dragged = identify_f0(simulate(tr, d, map, 0.0, 1), d, map, p).f0_n;
  const double per_nm = (dragged - base) / (d.ratio_1 / d.ratio_2);  // per N m of clutch torque
  EXPECT_NEAR(per_nm, 1.0 / (m_mean * map.mu * map.radius_m * map.faces), 1.0);
  tr.ofg_torque_nm = 0;
  DrivelineCalibration heavy = d;
  heavy.vehicle_inertia_kgm2 *= 1.01;
  const double f_heavy = identify_f0(simulate(tr, d, map, 0.0, 1), heavy, map, p).f0_n;
  std::printf("F0 per N m of clutch torque %.1f N; per 1 %% of vehicle inertia %.2f %%\n", per_nm, 100 * (base - f_heavy) / base);
  EXPECT_NEAR((base - f_heavy) / base, 0.01, 0.004);
}

TEST(F0Identification, RefusesWhatCannotGiveF0AndSaysWhy) {
  const DrivelineCalibration d;
  const ClutchTorqueMap map;
  const F0IdentificationParams p;
  InertiaPhaseSamples s = simulate(Truth{}, d, map, 0.0, 1);
  InertiaPhaseSamples unequal = s;
  unequal.wheel_radps.pop_back();
  EXPECT_FALSE(identify_f0(unequal, d, map, p).ok);
  EXPECT_NE(identify_f0(unequal, d, map, p).why.find("unequal"), std::string::npos);
  InertiaPhaseSamples short_window = s;
  for (auto* v : {&short_window.t_s, &short_window.output_radps, &short_window.wheel_radps, &short_window.pressure_pa,
                  &short_window.mu_ratio})
    v->resize(20);
  const F0Fit f = identify_f0(short_window, d, map, p);
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.why.find("shorter than"), std::string::npos) << f.why;
  InertiaPhaseSamples no_road = s;
  no_road.road_load_known = false;
  EXPECT_NE(identify_f0(no_road, d, map, p).why.find("road load"), std::string::npos);
  EXPECT_FALSE(identify_f0(InertiaPhaseSamples{}, d, map, p).ok);
}
