#include "clutch_hil/controller/feedback.hpp"

#include <algorithm>
#include <cmath>

namespace clutch_hil::controller {

double converter_torque_ratio(const DrivelineCalibration& c, double sr) {
  if (sr >= c.tc_coupling_sr) return 1.0;
  return c.tc_stall_torque_ratio - (c.tc_stall_torque_ratio - 1.0) * std::max(0.0, sr) / c.tc_coupling_sr;
}

double turbine_torque_nm(const DrivelineCalibration& c, double w_e, double w_t) {
  const double sr = w_t / std::max(w_e, 1.0);
  const double pump = c.tc_capacity_nms2 * (1.0 - std::pow(std::min(sr, 1.5), 8)) * w_e * std::abs(w_e);
  return converter_torque_ratio(c, sr) * pump;
}

double onc_torque_torque_phase_nm(const DrivelineCalibration& c, double t_t, double a_t, double a_o, double t_os) {
  return (c.ratio_1 * (t_t - c.turbine_inertia_kgm2 * a_t) - c.output_inertia_kgm2 * a_o - t_os) / (c.ratio_1 - c.ratio_2);
}

double onc_torque_inertia_phase_nm(const DrivelineCalibration& c, double a_o, double t_os) {
  return (t_os + c.output_inertia_kgm2 * a_o) / c.ratio_2;
}

void detector_reset(DetectorState& s) { s = DetectorState{}; }

namespace {
// Least-squares line through (t, y); returns false when degenerate.
bool fit_line(const std::vector<double>& t, const std::vector<double>& y, size_t from, size_t to, double& slope,
              double& intercept) {
  const size_t n = to - from;
  if (n < 3) return false;
  double st = 0, sy = 0, stt = 0, sty = 0;
  for (size_t i = from; i < to; ++i) {
    st += t[i];
    sy += y[i];
    stt += t[i] * t[i];
    sty += t[i] * y[i];
  }
  const double d = static_cast<double>(n) * stt - st * st;
  if (std::abs(d) < 1e-18) return false;
  slope = (static_cast<double>(n) * sty - st * sy) / d;
  intercept = (sy - slope * st) / static_cast<double>(n);
  return slope > 0;
}
}  // namespace

void detector_add(DetectorState& s, double t, double torque_raw, const DetectorParams& p) {
  s.window.push_back(torque_raw);
  while (static_cast<int>(s.window.size()) > std::max(1, p.average)) s.window.pop_front();
  double torque = 0;
  for (double v : s.window) torque += v;
  torque /= static_cast<double>(s.window.size());
  s.t_s.push_back(t);
  s.torque_nm.push_back(torque);
  const size_t n = s.t_s.size();
  if (s.t23_s < 0 && torque > p.high_nm) {
    // Samples of this rise: back from now to the last time the torque was below `low`.
    size_t from = n - 1;
    while (from > 0 && s.torque_nm[from - 1] > p.low_nm) --from;
    double slope = 0, icept = 0;
    if (fit_line(s.t_s, s.torque_nm, from, n, slope, icept)) s.t23_s = -icept / slope - p.lag_s;
    else s.t23_s = t - p.lag_s;
    s.t23_s = std::min(s.t23_s, t - p.lag_s);
  }
  if (s.t23_s >= 0 && s.t34_s < 0 && torque > p.region3_max_nm * p.region4_margin) {
    // The jump of Region 4: fit its first samples and take where it leaves the
    // Region-3 ceiling.
    size_t from = n - 1;
    while (from > 0 && s.torque_nm[from - 1] > p.region3_max_nm * 0.9 && n - from < 8) --from;
    double slope = 0, icept = 0;
    double t_cross = t;
    if (fit_line(s.t_s, s.torque_nm, from, n, slope, icept)) t_cross = (p.region3_max_nm - icept) / slope;
    s.t34_s = std::max(s.t23_s, std::min(t_cross, t) - p.lag_s);
  }
}

}  // namespace clutch_hil::controller
