// Energy bookkeeping of the driveline: without friction and damping the mechanical energy
// is conserved to the integrator's tolerance; with them, the energy lost equals the work
// integrated for each loss (converter, clutch slip, shaft damper, road).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "clutch_hil/plant/integrator.hpp"
#include "plant_test_util.hpp"

using namespace clutch_hil::plant;
using namespace clutch_hil::plant::testing;

TEST(Energy, ConservedWithoutFrictionAndDamping) {
  PlantParams p;
  DrivelineParams& d = p.driveline;
  d.engine_map_torque_nm.assign(d.engine_map_torque_nm.size(), 0.0);
  d.engine_friction_nm = d.engine_friction_per_radps = d.engine_idle_radps = 0;
  d.tc_capacity_nms2 = 0;       // engine decoupled
  d.shaft_damping_nmsprad = 0;
  d.rolling_coeff = d.drag_area_m2 = d.grade = 0;
  // OFG locked, ONC released: turbine-output inertia against the vehicle on the shaft spring.
  State x{};
  x[ix::kEngine] = 150;
  x[ix::kWheel] = 15;
  x[ix::kOutput] = d.final_drive * x[ix::kWheel] + 3.0;
  x[ix::kTurbine] = d.ratio_1 * x[ix::kOutput];
  x[ix::kTwist] = 0.2;
  x[ix::kOncX] = p.onc.x_max_m;
  x[ix::kOncVolume] = chamber_capacity_m3(p.onc, p.onc.x_max_m) - p.onc.drainable_m3;
  x[ix::kOfgX] = 0;
  x[ix::kOfgSupply] = 1.6e6;
  x[ix::kOfgVolume] = volume_for_pressure_m3(p.ofg, 0, 1.6e6);
  Modes m;
  m.ofg_piston = PistonMode::kPlates;
  m.ofg = FrictionMode::kLocked;
  const Inputs u{0.0, 1.6e6, 0.5};
  const State scales = state_scales(p);
  std::vector<double> atol(scales.begin(), scales.end());
  for (double& a : atol) a *= 1e-8;
  CvodeIntegrator integ(
      ix::kSize, 0,
      [&](double, const double* y, double* f) {
        State xs, fs;
        std::copy(y, y + ix::kSize, xs.begin());
        derivatives(xs, u, p, m, fs);
        std::copy(fs.begin(), fs.end(), f);
      },
      [](double, const double*, double*) {}, 1e-9, atol, 1e-3);
  integ.reinit(0, x.data());
  const double e0 = outputs(x, u, p, m).kinetic_energy_j;
  double worst = 0;
  for (int k = 1; k <= 2000; ++k) {
    integ.advance(k * 1e-3, [](double, double*, const int*) {});
    std::copy(integ.y(), integ.y() + ix::kSize, x.begin());
    worst = std::max(worst, std::abs(outputs(x, u, p, m).kinetic_energy_j - e0) / e0);
  }
  std::printf("energy %.3f J; worst relative drift over 2 s of shaft oscillation: %.2e\n", e0, worst);
  EXPECT_GT(std::abs(x[ix::kTwist]), 0.0);  // it did oscillate
  EXPECT_LT(worst, 1e-6);
}

TEST(Energy, LossesEqualIntegratedDissipationThroughAShift) {
  PlantParams p;
  const ShiftRun r = run_shift(p, Profile::load(profile_path("baseline.csv")), 0.3);
  const Sample& a = r.samples.front();
  const Sample& b = r.samples.back();
  auto works = [](const State& x) {
    return x[ix::kWorkEngine] - x[ix::kWorkConverter] - x[ix::kWorkClutch] - x[ix::kWorkDamper] - x[ix::kWorkRoad];
  };
  const double d_kinetic = b.kinetic_j - a.kinetic_j;
  const double net_work = works(b.x) - works(a.x);
  const double engine = b.x[ix::kWorkEngine] - a.x[ix::kWorkEngine];
  const double clutch = b.x[ix::kWorkClutch] - a.x[ix::kWorkClutch];
  std::printf("engine work %.1f J, converter loss %.1f J, clutch slip %.1f J, damper %.2f J, road %.1f J; kinetic change %.2f J; residual %.3e J\n",
              engine, b.x[ix::kWorkConverter] - a.x[ix::kWorkConverter], clutch, b.x[ix::kWorkDamper] - a.x[ix::kWorkDamper],
              b.x[ix::kWorkRoad] - a.x[ix::kWorkRoad], d_kinetic, d_kinetic - net_work);
  EXPECT_GT(clutch, 100.0);  // a real shift dissipates in the clutches
  EXPECT_LT(std::abs(d_kinetic - net_work), 1e-3 * engine);
}
