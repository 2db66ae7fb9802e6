// The thesis's system-identification model of section 2.3, (2.1)-(2.3), for comparison
// with the physics-based low-order model (the thesis claims it is much more sensitive to
// off-nominal conditions). Transfer functions per region, switched at calibrated times
// since the fill started (the model has no state that could tell it when to switch):
//   Regions 1-2 (2.1): (Kp1 / (1 + Tp1 s) + 1 / (Tp2 s)) e^{-Td1 s}
//   Region 3    (2.2): Kp2 / (s (1 + Tp3 s)) e^{-Td2 s}
//   Region 4    (2.3): Kp3 / (1 + Tp4 s) e^{-Td2 s}
// Each region's response starts from the output where the previous one left it.
// Test-only code: the controller never uses this model.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>

namespace clutch_hil::sysid {

struct SysIdParams {
  double kp1 = 0.2, tp1 = 0.02, tp2 = 5.0, td1 = 0.03;
  double kp2 = 0.5, tp3 = 0.02, td2 = 0.005;
  double kp3 = 1.0, tp4 = 0.01;
  double t23_s = 0.15, t34_s = 0.38;  // switching times, calibrated
};

inline std::vector<double> response(const std::vector<double>& u, double dt, const SysIdParams& p) {
  std::vector<double> y(u.size(), 0.0);
  auto delayed = [&](size_t k, double d) {
    const long lag = std::lround(d / dt);
    return static_cast<long>(k) - lag >= 0 ? u[static_cast<size_t>(static_cast<long>(k) - lag)] : 0.0;
  };
  double y1 = 0, y2 = 0, z3 = 0, v3 = 0, y4 = 0, base = 0;
  int region = 12;
  for (size_t k = 0; k < u.size(); ++k) {
    const double t = static_cast<double>(k) * dt;
    const double prev = k ? y[k - 1] : 0.0;
    if (region == 12 && t >= p.t23_s) { region = 3; base = prev; z3 = v3 = 0; }
    if (region == 3 && t >= p.t34_s) { region = 4; y4 = prev; }
    if (region == 12) {
      const double ud = delayed(k, p.td1);
      y1 += dt / p.tp1 * (p.kp1 * ud - y1);
      y2 += dt * ud / p.tp2;
      y[k] = y1 + y2;
    } else if (region == 3) {
      v3 += dt / p.tp3 * (delayed(k, p.td2) - v3);  // the lag 1 / (1 + Tp3 s)
      z3 += dt * p.kp2 * v3;                         // the integrator Kp2 / s
      y[k] = base + z3;
    } else {
      y4 += dt / p.tp4 * (p.kp3 * delayed(k, p.td2) - y4);
      y[k] = y4;
    }
  }
  return y;
}

}  // namespace clutch_hil::sysid
