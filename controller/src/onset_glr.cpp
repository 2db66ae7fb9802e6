#include "clutch_hil/controller/onset_glr.hpp"

#include <algorithm>
#include <cmath>

namespace clutch_hil::controller {

namespace {
using S = DrivelineObserverState;
using Vec = Eigen::Matrix<double, S::kN, 1>;

// The calibrated onset shape q(s), in N m per unit of amplitude (onset_glr.hpp).
double shape_q(double s, double tc_s, double ramp_s) { return (1 - std::exp(-s / tc_s)) + s / ramp_s; }
}  // namespace

OnsetGlrState onset_glr_start(const DrivelineObserverState& h0, const DrivelineCalibration& cal, double dt_s,
                              const OnsetGlrParams& p) {
  OnsetGlrState s;
  s.dt_s = dt_s;
  s.s_inv = h0.innovation_cov.inverse();
  const auto h = driveline_measurement_matrix(cal);
  const int n = std::max(2, p.window);
  // The zero-torque filter's response to a unit ramp and a unit step of clutch torque: the
  // true deviation follows the model, the filter's estimate follows it as far as its gain
  // lets it with the clutch's torque held at zero.
  auto signature = [&](double torque0, double rate0) {
    std::vector<OnsetGlrState::Meas> out;
    out.reserve(static_cast<size_t>(n));
    Vec truth = Vec::Zero(), est = Vec::Zero();
    truth(S::kTc) = torque0;
    truth(S::kTcRate) = rate0;
    for (int m = 0; m < n; ++m) {
      truth = h0.transition * truth;
      est = h0.transition * est;
      est(S::kTc) = est(S::kTcRate) = 0;
      const OnsetGlrState::Meas g = h * (truth - est);
      est += h0.gain * g;
      est(S::kTc) = est(S::kTcRate) = 0;
      out.push_back(g);
    }
    return out;
  };
  s.ramp = signature(0.0, 1.0);
  s.step = signature(1.0, 0.0);
  if (p.shape_tc_s > 0) {
    // The shape's signature by superposition of its increments on the step's.
    s.shape_tc_s = p.shape_tc_s;
    s.shape_ramp_s = p.shape_ramp_s;
    s.shape.assign(static_cast<size_t>(n), OnsetGlrState::Meas::Zero());
    for (int l = 0; l < n; ++l) {
      const double dq =
          shape_q((l + 1) * dt_s, p.shape_tc_s, p.shape_ramp_s) - shape_q(l * dt_s, p.shape_tc_s, p.shape_ramp_s);
      for (int m = l; m < n; ++m) s.shape[static_cast<size_t>(m)] += dq * s.step[static_cast<size_t>(m - l)];
    }
    s.shape_info.assign(1, 0.0);
    for (const auto& g : s.shape) s.shape_info.push_back(s.shape_info.back() + g.dot(s.s_inv * g));
  }
  s.info.reserve(static_cast<size_t>(n) + 1);
  s.info.push_back(Eigen::Matrix2d::Zero());
  for (int m = 0; m < n; ++m) {
    const auto& g = s.ramp[static_cast<size_t>(m)];
    const auto& f = s.step[static_cast<size_t>(m)];
    Eigen::Matrix2d d;
    d(0, 0) = g.dot(s.s_inv * g);
    d(1, 1) = f.dot(s.s_inv * f);
    d(0, 1) = d(1, 0) = g.dot(s.s_inv * f);
    s.info.push_back(s.info.back() + d);
  }
  s.ready = true;
  return s;
}

namespace {
// Best non-negative (ramp, step) for one candidate: the joint fit, else a one-term fit.
struct Fit {
  double b = 0, a = 0, llr = 0;
};
Fit fit(const Eigen::Vector2d& v, const Eigen::Matrix2d& d) {
  Fit best;
  const double det = d.determinant();
  if (det > 1e-12 * d(0, 0) * d(1, 1)) {
    const Eigen::Vector2d th = d.inverse() * v;
    if (th(0) >= 0 && th(1) >= 0) return {th(0), th(1), v.dot(th)};
  }
  if (d(0, 0) > 0 && v(0) > 0) best = {v(0) / d(0, 0), 0.0, v(0) * v(0) / d(0, 0)};
  if (d(1, 1) > 0 && v(1) > 0 && v(1) * v(1) / d(1, 1) > best.llr) best = {0.0, v(1) / d(1, 1), v(1) * v(1) / d(1, 1)};
  return best;
}
}  // namespace

void onset_glr_add(OnsetGlrState& s, double t, const DrivelineObserverState& h0, const OnsetGlrParams& p) {
  if (!s.ready) return;
  s.t_s.push_back(t);
  s.w.push_back(s.s_inv * h0.innovation);
  const int k = static_cast<int>(s.t_s.size()) - 1;
  const int n = static_cast<int>(s.ramp.size());
  const int first = std::max(0, k - n + 1);
  // l_j for every candidate onset j (the first sample the torque acts on).
  std::vector<Fit> fits(static_cast<size_t>(k - first + 1));
  int best = -1;
  for (int j = first; j <= k; ++j) {
    const size_t idx = static_cast<size_t>(j - first);
    if (s.shape_tc_s > 0) {
      // One amplitude A >= 0 of the calibrated shape (kept in b).
      double v = 0;
      for (int i = j; i <= k; ++i) v += s.shape[static_cast<size_t>(i - j)].dot(s.w[static_cast<size_t>(i)]);
      const double d = s.shape_info[static_cast<size_t>(k - j + 1)];
      fits[idx] = v > 0 && d > 0 ? Fit{v / d, 0.0, v * v / d} : Fit{};
    } else {
      Eigen::Vector2d v = Eigen::Vector2d::Zero();
      for (int i = j; i <= k; ++i) {
        const auto& w = s.w[static_cast<size_t>(i)];
        v(0) += s.ramp[static_cast<size_t>(i - j)].dot(w);
        v(1) += s.step[static_cast<size_t>(i - j)].dot(w);
      }
      fits[idx] = fit(v, s.info[static_cast<size_t>(k - j + 1)]);
    }
    if (best < 0 || fits[idx].llr > fits[static_cast<size_t>(best - first)].llr) best = j;
  }
  if (best < 0) return;
  const size_t bi = static_cast<size_t>(best - first);
  // The torque starts one sample before its first effect; between samples by the vertex
  // of the parabola through the neighbouring likelihoods.
  double onset = best > 0 ? s.t_s[static_cast<size_t>(best - 1)] : s.t_s.front() - s.dt_s;
  if (bi > 0 && bi + 1 < fits.size()) {
    const double a = fits[bi - 1].llr, m = fits[bi].llr, c = fits[bi + 1].llr, denom = a - 2 * m + c;
    if (denom < 0) onset += std::clamp(0.5 * (a - c) / denom, -0.5, 0.5) * s.dt_s;
  }
  s.onset_s = onset;
  s.slope_nmps = fits[bi].b;
  s.step_nm = fits[bi].a;
  s.llr = fits[bi].llr;
  const double rise = s.shape_tc_s > 0 ? s.slope_nmps * shape_q(t - onset, s.shape_tc_s, s.shape_ramp_s)
                                       : s.step_nm + s.slope_nmps * (t - onset);
  if (!s.detected && s.llr >= p.z * p.z && rise >= p.rise_nm) s.detected = true;
}

}  // namespace clutch_hil::controller
