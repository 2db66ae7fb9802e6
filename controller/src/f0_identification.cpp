#include "clutch_hil/controller/f0_identification.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace clutch_hil::controller {

F0Fit identify_f0(const InertiaPhaseSamples& s, const DrivelineCalibration& d, const ClutchTorqueMap& map,
                  const F0IdentificationParams& p) {
  F0Fit f;
  const size_t n = s.t_s.size();
  if (s.output_radps.size() != n || s.wheel_radps.size() != n || s.pressure_pa.size() != n || s.mu_ratio.size() != n) {
    f.why = "inertia-phase samples of unequal length";
    return f;
  }
  if (!s.road_load_known) {
    f.why = "no road load (the driveline observer is off)";
    return f;
  }
  if (n < static_cast<size_t>(std::max(3, p.min_samples))) {
    f.why = fmt::format("{} inertia-phase samples, fewer than {}", n, std::max(3, p.min_samples));
    return f;
  }
  f.window_s = s.t_s.back() - s.t_s.front();
  if (f.window_s < p.min_window_s) {
    f.window_s = std::max(0.0, f.window_s);
    f.why = fmt::format("inertia-phase window {:.0f} ms, shorter than {:.0f} ms", 1e3 * f.window_s, 1e3 * p.min_window_s);
    return f;
  }
  // z_i = y_i - r2 k A I1_i = c - r2 k F0 I2_i, k = mu R N: a line in I2 whose slope is F0.
  const double k = map.mu * map.radius_m * map.faces;
  const double t0 = s.t_s.front();
  double i1 = 0, i2 = 0;
  double sx = 0, sz = 0, sxx = 0, sxz = 0;
  for (size_t i = 0; i < n; ++i) {
    if (i > 0) {
      const double h = s.t_s[i] - s.t_s[i - 1];
      i1 += 0.5 * h * (s.mu_ratio[i] * s.pressure_pa[i] + s.mu_ratio[i - 1] * s.pressure_pa[i - 1]);
      i2 += 0.5 * h * (s.mu_ratio[i] + s.mu_ratio[i - 1]);
    }
    const double y = d.output_inertia_kgm2 * s.output_radps[i] +
                     (d.vehicle_inertia_kgm2 * s.wheel_radps[i] + s.road_load_nm * (s.t_s[i] - t0)) / d.final_drive;
    const double z = y - d.ratio_2 * k * map.area_m2 * i1;
    sx += i2;
    sz += z;
    sxx += i2 * i2;
    sxz += i2 * z;
  }
  const double dn = static_cast<double>(n);
  const double var = sxx - sx * sx / dn;
  if (!(var > 0)) {
    f.why = "no friction in the window";
    return f;
  }
  const double slope = (sxz - sx * sz / dn) / var;
  f.f0_n = -slope / (d.ratio_2 * k);
  f.clutch_torque_nm = k * (map.area_m2 * i1 - f.f0_n * i2) / f.window_s;
  if (!(f.f0_n > 0) || f.clutch_torque_nm <= 0) {
    f.why = fmt::format("implausible: F0 {:.0f} N from a mean clutch torque of {:.1f} N m", f.f0_n, f.clutch_torque_nm);
    return f;
  }
  f.ok = true;
  return f;
}

}  // namespace clutch_hil::controller
