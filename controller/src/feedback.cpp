#include "clutch_hil/controller/feedback.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>

namespace clutch_hil::controller {

double converter_torque_ratio(const DrivelineCalibration& c, double sr) {
  if (sr >= c.tc_coupling_sr) return 1.0;
  return c.tc_stall_torque_ratio - (c.tc_stall_torque_ratio - 1.0) * std::max(0.0, sr) / c.tc_coupling_sr;
}

double pump_torque_nm(const DrivelineCalibration& c, double w_e, double w_t) {
  const double sr = w_t / std::max(w_e, 1.0);
  return c.tc_capacity_nms2 * (1.0 - std::pow(std::min(sr, 1.5), 8)) * w_e * std::abs(w_e);
}

double turbine_torque_nm(const DrivelineCalibration& c, double w_e, double w_t) {
  return converter_torque_ratio(c, w_t / std::max(w_e, 1.0)) * pump_torque_nm(c, w_e, w_t);
}

double engine_speed_step_radps(const DrivelineCalibration& c, double w_e, double w_t, double t_e, double dt) {
  return w_e + dt * (t_e - pump_torque_nm(c, w_e, w_t)) / c.engine_inertia_kgm2;
}

double onc_torque_torque_phase_nm(const DrivelineCalibration& c, double t_t, double a_t, double a_o, double t_os) {
  return (c.ratio_1 * (t_t - c.turbine_inertia_kgm2 * a_t) - c.output_inertia_kgm2 * a_o - t_os) / (c.ratio_1 - c.ratio_2);
}

double onc_torque_inertia_phase_nm(const DrivelineCalibration& c, double a_o, double t_os) {
  return (t_os + c.output_inertia_kgm2 * a_o) / c.ratio_2;
}

void detector_reset(DetectorState& s) { s = DetectorState{}; }

namespace {
// Least-squares line through (t, y)[from, to); false when degenerate (fewer than 3).
bool fit_line(const std::vector<double>& t, const std::vector<double>& y, size_t from, size_t to, double& slope,
              double& intercept) {
  const size_t n = to - from;
  if (n < 3) return false;
  // Centred on the first sample: absolute times of minutes would cost the sums precision.
  const double t0 = t[from];
  double st = 0, sy = 0, stt = 0, sty = 0;
  for (size_t i = from; i < to; ++i) {
    const double ti = t[i] - t0;
    st += ti;
    sy += y[i];
    stt += ti * ti;
    sty += ti * y[i];
  }
  const double d = static_cast<double>(n) * stt - st * st;
  if (std::abs(d) < 1e-18) return false;
  slope = (static_cast<double>(n) * sty - st * sy) / d;
  intercept = (sy - slope * st) / static_cast<double>(n) - slope * t0;
  return true;
}

// Between grid points: the vertex of the parabola through the residuals at k - 1, k and
// k + 1, in grid steps within [-0.5, 0.5]; NaN where they do not bend upwards.
double vertex_offset(const std::vector<double>& sse, size_t k) {
  const double a = sse[k - 1], m = sse[k], c = sse[k + 1];
  const double denom = a - 2 * m + c;
  if (!(denom > 0)) return std::numeric_limits<double>::quiet_NaN();
  return std::clamp(0.5 * (a - c) / denom, -0.5, 0.5);
}
}  // namespace

HingeFit fit_hinge(const std::vector<double>& t_abs, const std::vector<double>& y) {
  HingeFit best;
  const size_t n = t_abs.size();
  if (n < 8) return best;
  const double t0 = t_abs.front();
  // Suffix sums so that each candidate tau costs O(1): the hinge regressor is t - tau on
  // the samples after tau and 0 before.
  std::vector<double> st(n + 1, 0), stt(n + 1, 0), sy(n + 1, 0), sty(n + 1, 0);
  for (size_t i = n; i-- > 0;) {
    const double ti = t_abs[i] - t0;
    st[i] = st[i + 1] + ti;
    stt[i] = stt[i + 1] + ti * ti;
    sy[i] = sy[i + 1] + y[i];
    sty[i] = sty[i + 1] + ti * y[i];
  }
  double syy = 0;
  for (double v : y) syy += v * v;
  const double nn = static_cast<double>(n);
  best.sse_const = syy - sy[0] * sy[0] / nn;
  // SSE of the hinge at tau with the samples k.. after it (or NaN if b <= 0).
  auto sse_at = [&](size_t k, double tau, double& c, double& b) {
    const double m = static_cast<double>(n - k);
    const double sh = st[k] - m * tau, shh = stt[k] - 2 * tau * st[k] + m * tau * tau, shy = sty[k] - tau * sy[k];
    const double det = nn * shh - sh * sh;
    if (det <= 1e-18) return std::numeric_limits<double>::quiet_NaN();
    c = (shh * sy[0] - sh * shy) / det;
    b = (nn * shy - sh * sy[0]) / det;
    if (b <= 0) return std::numeric_limits<double>::quiet_NaN();
    return syy - c * sy[0] - b * shy;
  };
  size_t best_k = 0;
  double best_sse = std::numeric_limits<double>::infinity(), best_c = 0, best_b = 0;
  std::vector<double> sse(n, std::numeric_limits<double>::quiet_NaN());
  for (size_t k = 1; k + 3 <= n; ++k) {
    double c, b;
    sse[k] = sse_at(k, t_abs[k] - t0, c, b);
    if (sse[k] < best_sse) {
      best_sse = sse[k];
      best_k = k;
      best_c = c;
      best_b = b;
    }
  }
  if (best_k == 0) return best;
  double tau = t_abs[best_k] - t0;
  if (best_k >= 2 && best_k + 1 < n && std::isfinite(sse[best_k - 1]) && std::isfinite(sse[best_k + 1])) {
    const double h = vertex_offset(sse, best_k);
    if (std::isfinite(h)) {
      const double step = h < 0 ? t_abs[best_k] - t_abs[best_k - 1] : t_abs[best_k + 1] - t_abs[best_k];
      tau += h * step;
      const size_t k = h < 0 ? best_k : best_k + 1;  // first sample after the refined tau
      double cc, bb;
      const double s = sse_at(k, tau, cc, bb);
      if (std::isfinite(s)) {
        best_sse = s;
        best_c = cc;
        best_b = bb;
      }
    }
  }
  best.ok = true;
  best.tau_s = tau + t0;
  best.offset = best_c;
  best.slope = best_b;
  best.sse = best_sse;
  return best;
}

KinkFit fit_kink(const std::vector<double>& t_abs, const std::vector<double>& y, size_t from) {
  KinkFit best;
  const size_t n = t_abs.size();
  if (n < from + 8) return best;
  const size_t m = n - from;
  const double t0 = t_abs[from];
  // Suffix sums over the samples from `from` on, so that each candidate costs O(1).
  std::vector<double> su(m + 1, 0), suu(m + 1, 0), sy(m + 1, 0), suy(m + 1, 0);
  for (size_t i = m; i-- > 0;) {
    const double u = t_abs[from + i] - t0, v = y[from + i];
    su[i] = su[i + 1] + u;
    suu[i] = suu[i + 1] + u * u;
    sy[i] = sy[i + 1] + v;
    suy[i] = suy[i + 1] + u * v;
  }
  double syy = 0;
  for (size_t i = from; i < n; ++i) syy += y[i] * y[i];
  const double mm = static_cast<double>(m);
  {
    Eigen::Matrix2d a;
    a << mm, su[0], su[0], suu[0];
    const Eigen::Vector2d r(sy[0], suy[0]);
    if (std::abs(a.determinant()) <= 1e-18) return best;
    best.sse_line = syy - r.dot(a.inverse() * r);
  }
  // SSE of the kink at tau with the samples k.. after it (NaN where b <= 0).
  auto sse_at = [&](size_t k, double tau, Eigen::Vector3d& theta) {
    const double q = static_cast<double>(m - k);
    const double sh = su[k] - q * tau, shh = suu[k] - 2 * tau * su[k] + q * tau * tau;
    const double suh = suu[k] - tau * su[k], shy = suy[k] - tau * sy[k];
    Eigen::Matrix3d a;
    a << mm, su[0], sh, su[0], suu[0], suh, sh, suh, shh;
    const Eigen::Vector3d r(sy[0], suy[0], shy);
    if (std::abs(a.determinant()) <= 1e-24) return std::numeric_limits<double>::quiet_NaN();
    theta = a.inverse() * r;
    if (theta(2) <= 0) return std::numeric_limits<double>::quiet_NaN();
    return syy - theta.dot(r);
  };
  size_t best_k = 0;
  double best_sse = std::numeric_limits<double>::infinity();
  Eigen::Vector3d best_theta = Eigen::Vector3d::Zero();
  std::vector<double> sse(m, std::numeric_limits<double>::quiet_NaN());
  for (size_t k = 2; k + 3 <= m; ++k) {
    Eigen::Vector3d th;
    sse[k] = sse_at(k, t_abs[from + k] - t0, th);
    if (sse[k] < best_sse) {
      best_sse = sse[k];
      best_k = k;
      best_theta = th;
    }
  }
  if (best_k == 0) return best;
  double tau = t_abs[from + best_k] - t0;
  if (best_k >= 3 && best_k + 1 < m && std::isfinite(sse[best_k - 1]) && std::isfinite(sse[best_k + 1])) {
    const double h = vertex_offset(sse, best_k);  // between grid points, as fit_hinge
    if (std::isfinite(h)) {
      const double step = h < 0 ? t_abs[from + best_k] - t_abs[from + best_k - 1]
                                : t_abs[from + best_k + 1] - t_abs[from + best_k];
      tau += h * step;
      Eigen::Vector3d th;
      const double s = sse_at(h < 0 ? best_k : best_k + 1, tau, th);
      if (std::isfinite(s)) {
        best_sse = s;
        best_theta = th;
      }
    }
  }
  best.ok = true;
  best.tau_s = tau + t0;
  best.offset = best_theta(0);
  best.slope_before = best_theta(1);
  best.slope_after = best_theta(1) + best_theta(2);
  best.sse = best_sse;
  return best;
}

void detector_add(DetectorState& s, double t, double torque, double ceiling_nm, const DetectorParams& p) {
  s.t_s.push_back(t);
  s.torque_nm.push_back(torque);
  const size_t n = s.t_s.size();
  if (s.t23_s < 0) {
    if (!p.t23_from_hinge) return;
    const HingeFit h = fit_hinge(s.t_s, s.torque_nm);
    if (!h.ok) return;
    const double rise = h.slope * (t - h.tau_s);
    const double noise_var = h.sse / static_cast<double>(std::max<size_t>(1, n - 3));
    if (rise >= p.rise_nm && h.sse_const - h.sse >= p.z * p.z * noise_var) {
      s.t23_s = h.tau_s - p.t23_lag_s;
      s.offset_nm = h.offset;
    }
    return;
  }
  if (!p.t34_from_ceiling) return;
  // From here on the samples are compared with the ceiling with the tare removed.
  s.window.push_back(torque - s.offset_nm);
  while (static_cast<int>(s.window.size()) > std::max(1, p.average)) s.window.pop_front();
  double mean = 0;
  for (double v : s.window) mean += v;
  mean /= static_cast<double>(s.window.size());
  if (s.t34_s < 0 && mean > ceiling_nm + p.ceiling_margin_nm)
    s.t34_s = std::max(s.t23_s, ceiling_crossing_s(s, ceiling_nm, t, p) - p.lag_s);
}

double ceiling_crossing_s(const DetectorState& s, double ceiling_nm, double now_s, const DetectorParams& p) {
  const size_t n = s.t_s.size();
  if (n == 0) return now_s;
  const size_t from = n > static_cast<size_t>(p.crossing_fit) ? n - static_cast<size_t>(p.crossing_fit) : 0;
  std::vector<double> tared(s.torque_nm.begin() + static_cast<std::ptrdiff_t>(from), s.torque_nm.end());
  for (double& v : tared) v -= s.offset_nm;
  std::vector<double> ts(s.t_s.begin() + static_cast<std::ptrdiff_t>(from), s.t_s.end());
  double slope = 0, icept = 0;
  if (fit_line(ts, tared, 0, ts.size(), slope, icept) && slope > 0)
    return std::clamp((ceiling_nm - icept) / slope, ts.front(), std::max(ts.front(), now_s));
  return now_s;
}

void breakaway_add(BreakawayState& s, double t, double ofg_slip_radps, const BreakawayParams& p) {
  if (s.t34_s >= 0) return;
  s.t_s.push_back(t);
  s.slip_radps.push_back(-ofg_slip_radps);  // the turbine falls behind r1 w_o: rising
  const HingeFit h = fit_hinge(s.t_s, s.slip_radps);
  if (!h.ok) return;
  const double n = static_cast<double>(s.t_s.size());
  const double noise_var = h.sse / std::max(1.0, n - 3);
  const double rise = h.slope * (t - h.tau_s);
  if (s.seen_samples < 0 && rise >= p.rise_radps && h.sse_const - h.sse >= p.z * p.z * noise_var) s.seen_samples = 0;
  else if (s.seen_samples >= 0) ++s.seen_samples;
  if (s.seen_samples >= p.settle_samples) {
    s.t34_s = h.tau_s;
    s.slope_radps2 = h.slope;
  }
}

void breakaway_watch_add(BreakawayState& s, double t, double ofg_slip_radps, const BreakawayParams& p) {
  if ((s.t34_s >= 0 && !s.provisional) || s.stopped) return;
  if (!p.look_past) {
    breakaway_add(s, t, ofg_slip_radps, p);
    if (s.t34_s >= 0 && s.slope_radps2 < p.steep_radps2) {
      s.slow_t34_s = s.t34_s;
      s.t34_s = -1;
      s.stopped = true;
    }
    return;
  }
  auto look_past = [&s](double corner_s) {
    s.slow_t34_s = corner_s;
    s.seen_samples = -1;
    s.kink_steepest_radps2 = 0;
    s.kink_from = static_cast<std::size_t>(std::lower_bound(s.t_s.begin(), s.t_s.end(), corner_s) - s.t_s.begin());
  };
  if (s.slow_t34_s < 0) {
    breakaway_add(s, t, ofg_slip_radps, p);
    if (s.t34_s < 0 || s.slope_radps2 >= p.clearly_steep * p.steep_radps2) return;
    // Steep, but not by so much that a creep's noisy slope could not have made it: held
    // while the watch looks on past it for a steeper kink.
    s.provisional = s.slope_radps2 >= p.steep_radps2;
    s.provisional_until_s = s.t34_s + p.recheck_s;
    look_past(s.t34_s);
    if (!s.provisional) s.t34_s = -1;
    return;
  }
  if (s.provisional && t > s.provisional_until_s) {
    s.provisional = false;
    return;
  }
  s.t_s.push_back(t);
  s.slip_radps.push_back(-ofg_slip_radps);
  const KinkFit k = fit_kink(s.t_s, s.slip_radps, s.kink_from);
  if (!k.ok) return;
  const double n = static_cast<double>(s.t_s.size() - s.kink_from);
  const double noise_var = k.sse / std::max(1.0, n - 4);
  const double rise = (k.slope_after - k.slope_before) * (t - k.tau_s);
  if (s.seen_samples < 0 && rise >= p.rise_radps && k.sse_line - k.sse >= p.z * p.z * noise_var) s.seen_samples = 0;
  else if (s.seen_samples >= 0) ++s.seen_samples;
  if (s.seen_samples < 0) return;
  s.kink_steepest_radps2 = std::max(s.kink_steepest_radps2, k.slope_after);
  if (s.seen_samples < p.settle_samples) return;
  const double steepest = s.kink_steepest_radps2;
  if (steepest >= p.steep_radps2 && steepest >= p.clearly_steep * std::max(0.0, k.slope_before)) {
    s.t34_s = k.tau_s;
    s.slope_radps2 = steepest;
    s.provisional = false;
    return;
  }
  look_past(k.tau_s);  // another slow one: past it in turn
}

}  // namespace clutch_hil::controller
