// The theta0 adapter on the model's own nonlinear map: a "true" clutch is the low-order
// model with other K1, K2; from 25 initial conditions (5 x 5 grid across the bounds, F0
// nominal, as the thesis's section 3.3.3) the adapter must drive e = (e_t23, e_t34) to
// zero. And F0 from Region-4 (pressure, torque) samples.
#include "clutch_hil/controller/adapter.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

using namespace clutch_hil::controller;

namespace {
std::vector<double> baseline_commands() {
  std::vector<double> c;
  for (double t = 0; t < 1.2; t += 0.002) c.push_back(t < 0.1 ? 600e3 : t < 0.3 ? 140e3 + 1e5 * t : 160e3 + 9e5 * (t - 0.3));
  return c;
}

// The "true" clutch: the low-order model with other flow coefficients than the calibration.
ClutchModelParams true_clutch(ClutchModelParams m) {
  m.k1_fill *= 1.6;
  m.k2_fill *= 0.7;
  return m;
}

int run_grid(JacobianMethod method, int* worst_updates) {
  const ClutchModelParams calib;
  const auto cmd = baseline_commands();
  const Eigen::Vector2d t_true = model_event_times(cmd, 0.002, 80, true_clutch(calib));
  AdapterParams p;
  p.jacobian.method = method;
  p.identify_f0 = false;
  int converged = 0;
  *worst_updates = 0;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) {
      ClutchModelParams m = calib;
      AdapterState a = initial_adapter_state(calib);
      a.u = Eigen::Vector3d(0.3 + 0.5 * i, 0.3 + 0.5 * j, 1.0);  // 0.3 .. 2.3 of calibration
      apply_theta0(a, m);
      int ok_run = 0, n = 0;
      for (n = 1; n <= 30 && ok_run < 3; ++n) {
        ShiftEvidence ev;
        ev.cmd_pa = cmd;
        ev.e = model_event_times(cmd, 0.002, 80, m) - t_true;
        ok_run = ev.e.cwiseAbs().maxCoeff() <= 0.005 ? ok_run + 1 : 0;
        a = adapter_update(a, ev, m, p);
      }
      if (ok_run >= 3) {
        ++converged;
        *worst_updates = std::max(*worst_updates, n - 1);
      }
    }
  return converged;
}
}  // namespace

TEST(Adapter, ConvergesFromAGridOfInitialConditions) {
  for (auto m : {JacobianMethod::kKalman, JacobianMethod::kRls, JacobianMethod::kLms}) {
    int worst = 0;
    const int n = run_grid(m, &worst);
    std::printf("method %d: %d of 25 initial conditions converged (|e| <= 5 ms on 3 consecutive shifts), slowest in %d shifts\n",
                static_cast<int>(m), n, worst);
    if (m == JacobianMethod::kKalman) {
      EXPECT_GE(n, 24);
    }
  }
}

TEST(Adapter, StaysInsideThePhysicalBounds) {
  const ClutchModelParams calib;
  ClutchModelParams m = calib;
  AdapterState a = initial_adapter_state(calib);
  AdapterParams p;
  p.identify_f0 = false;
  const auto cmd = baseline_commands();
  for (int n = 0; n < 20; ++n) {
    ShiftEvidence ev;
    ev.cmd_pa = cmd;
    ev.e = Eigen::Vector2d(0.5, 0.5);  // an absurd error: the model far too slow, always
    a = adapter_update(a, ev, m, p);
    for (int i = 0; i < 3; ++i) {
      EXPECT_GE(a.u[i], p.lo[i] - 1e-12);
      EXPECT_LE(a.u[i], p.hi[i] + 1e-12);
    }
  }
}

// Detected times scatter (~15 ms on the plant). With full steps, a Jacobian re-learned from
// noisy error changes, stall re-initialisation and a line search judged on noisy times,
// the adapter chases that noise; the noise-robust settings (the model's finite-difference
// Jacobian kept, no re-initialisation or line search, a decaying gain) settle where the
// errors are zero on average. Judged on the noise-free model-vs-truth error after 40
// noisy shifts, mean over initial conditions and noise seeds.
TEST(Adapter, NoiseRobustSettingsAverageNoisyDetections) {
  const ClutchModelParams calib;
  const auto cmd = baseline_commands();
  const Eigen::Vector2d t_true = model_event_times(cmd, 0.002, 80, true_clutch(calib));
  auto final_error = [&](const AdapterParams& base) {
    double sum = 0;
    int n = 0;
    for (int seed = 1; seed <= 4; ++seed)
      for (double k1 : {0.5, 1.0, 2.0}) {
        std::mt19937_64 rng(static_cast<uint64_t>(seed));
        std::normal_distribution<double> noise(0.0, 0.015);
        AdapterParams p = base;
        p.identify_f0 = false;
        p.lo[2] = p.hi[2] = 1.0;
        ClutchModelParams m = calib;
        AdapterState a = initial_adapter_state(calib);
        a.u = Eigen::Vector3d(k1, 1.0, 1.0);
        apply_theta0(a, m);
        for (int s = 0; s < 40; ++s) {
          ShiftEvidence ev;
          ev.cmd_pa = cmd;
          ev.e = model_event_times(cmd, 0.002, 80, m) - t_true + Eigen::Vector2d(noise(rng), noise(rng));
          a = adapter_update(a, ev, m, p);
        }
        sum += (model_event_times(cmd, 0.002, 80, m) - t_true).cwiseAbs().maxCoeff();
        ++n;
      }
    return sum / n;
  };
  const double full = final_error(AdapterParams{}), robust = final_error(noise_robust(AdapterParams{}));
  std::printf("15 ms detection noise, 40 shifts: model vs truth %.1f ms with the thesis's settings, %.1f ms noise-robust\n",
              full * 1e3, robust * 1e3);
  EXPECT_LT(robust, 0.7 * full);
}
