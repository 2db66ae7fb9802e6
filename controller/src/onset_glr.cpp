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
  auto signature = [&](double torque0, double rate0, int len) {
    std::vector<OnsetGlrState::Meas> out;
    out.reserve(static_cast<size_t>(len));
    Vec truth = Vec::Zero(), est = Vec::Zero();
    truth(S::kTc) = torque0;
    truth(S::kTcRate) = rate0;
    for (int m = 0; m < len; ++m) {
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
  s.ramp = signature(0.0, 1.0, n);
  s.step = signature(1.0, 0.0, n);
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

// The fit of candidate onset j (the first sample the torque acts on) on samples j..last.
Fit candidate_fit(const OnsetGlrState& s, int j, int last) {
  if (s.shape_tc_s > 0) {
    // One amplitude A >= 0 of the calibrated shape (kept in b).
    double v = 0;
    for (int i = j; i <= last; ++i) v += s.shape[static_cast<size_t>(i - j)].dot(s.w[static_cast<size_t>(i)]);
    const double d = s.shape_info[static_cast<size_t>(last - j + 1)];
    return v > 0 && d > 0 ? Fit{v / d, 0.0, v * v / d} : Fit{};
  }
  Eigen::Vector2d v = Eigen::Vector2d::Zero();
  for (int i = j; i <= last; ++i) {
    const auto& w = s.w[static_cast<size_t>(i)];
    v(0) += s.ramp[static_cast<size_t>(i - j)].dot(w);
    v(1) += s.step[static_cast<size_t>(i - j)].dot(w);
  }
  return fit(v, s.info[static_cast<size_t>(last - j + 1)]);
}

// The best of candidates first..first+fits.size()-1 as an onset time: the torque starts one
// sample before its first effect; between samples by the vertex of the parabola through
// the neighbouring likelihoods.
double onset_time(const OnsetGlrState& s, const std::vector<Fit>& fits, int first, size_t bi) {
  const int best = first + static_cast<int>(bi);
  double onset = best > 0 ? s.t_s[static_cast<size_t>(best - 1)] : s.t_s.front() - s.dt_s;
  if (bi > 0 && bi + 1 < fits.size()) {
    const double a = fits[bi - 1].llr, m = fits[bi].llr, c = fits[bi + 1].llr, denom = a - 2 * m + c;
    if (denom < 0) onset += std::clamp(0.5 * (a - c) / denom, -0.5, 0.5) * s.dt_s;
  }
  return onset;
}

size_t best_of(const std::vector<Fit>& fits) {
  size_t b = 0;
  for (size_t i = 1; i < fits.size(); ++i)
    if (fits[i].llr > fits[b].llr) b = i;
  return b;
}

// Candidates within the span of the declared onset, each on at most the window of samples
// after it that the shape describes, up to the last sample (now: the torque phase is over;
// else once the last candidate has its whole window, ~70 ms after the declared onset).
// Not one data set for all: the zero-torque filter's innovations keep growing after the
// contact (the driveline runs away from its zero-torque twin), so the more samples after a
// candidate, the larger its likelihood. Where the samples end ~50 ms after the contact, as
// the torque phase does, the candidates near it share the last sample and the onset comes
// out closer: white noise, |error| p50 / p90 4.7 / 11.9 ms declared, 1.1 / 5.4 found again;
// on the plant (campaign-like learning runs, 3 plants x 4 seeds) t23 p95 13 -> 7-8 ms, mean
// within 0.7 ms; there every refinement came at the torque phase's end (60 of 60 shifts,
// nominal, 2 seeds), none at the cap. Where the samples run on to the cap, later candidates
// win: 16 / 22 ms in white noise (the OnsetGlr test prints both).
void refine(OnsetGlrState& s, const OnsetGlrParams& p, bool now) {
  const int k = static_cast<int>(s.t_s.size()) - 1;
  const int n = static_cast<int>(s.ramp.size());
  const int span = static_cast<int>(std::lround(p.refine_span_s / s.dt_s));
  int j0 = 0;
  while (j0 < k && s.t_s[static_cast<size_t>(j0)] < s.onset_s) ++j0;  // the declared onset's first sample
  const int first = std::max(0, j0 - span), last = std::min(k, j0 + span);
  if (!now && last + n - 1 > k) return;
  std::vector<Fit> fits;
  for (int j = first; j <= last; ++j) fits.push_back(candidate_fit(s, j, std::min(k, j + n - 1)));
  if (!fits.empty()) s.refined_s = onset_time(s, fits, first, best_of(fits));
}
}  // namespace

void onset_glr_refine_now(OnsetGlrState& s, const OnsetGlrParams& p) {
  if (onset_glr_refining(s, p) && !s.t_s.empty()) refine(s, p, true);
}

bool onset_glr_refining(const OnsetGlrState& s, const OnsetGlrParams& p) {
  return s.detected && p.refine_span_s > 0 && s.shape_tc_s > 0 && s.refined_s < 0;
}

void onset_glr_add(OnsetGlrState& s, double t, const DrivelineObserverState& h0, const OnsetGlrParams& p) {
  if (!s.ready) return;
  if (s.detected && !onset_glr_refining(s, p)) return;
  s.t_s.push_back(t);
  s.w.push_back(s.s_inv * h0.innovation);
  const int k = static_cast<int>(s.t_s.size()) - 1;
  const int n = static_cast<int>(s.ramp.size());
  if (s.detected) {
    // The samples end with the torque phase (onset_glr_refine_now), or at the latest when
    // the last candidate has its window.
    refine(s, p, false);
    return;
  }
  const int first = std::max(0, k - n + 1);
  // l_j for every candidate onset j.
  std::vector<Fit> fits;
  for (int j = first; j <= k; ++j) fits.push_back(candidate_fit(s, j, k));
  const size_t bi = best_of(fits);
  const double onset = onset_time(s, fits, first, bi);
  s.onset_s = onset;
  s.slope_nmps = fits[bi].b;
  s.step_nm = fits[bi].a;
  s.llr = fits[bi].llr;
  const double rise = s.shape_tc_s > 0 ? s.slope_nmps * shape_q(t - onset, s.shape_tc_s, s.shape_ramp_s)
                                       : s.step_nm + s.slope_nmps * (t - onset);
  if (!s.detected && s.llr >= p.z * p.z && rise >= p.rise_nm) s.detected = true;
}

}  // namespace clutch_hil::controller
