// Torque onset (t23) by a generalized likelihood ratio test on the innovations of the
// driveline observer with the on-coming clutch's torque held at zero (Willsky & Jones,
// "A generalized likelihood ratio approach to the detection and estimation of jumps in
// linear systems", IEEE TAC 1976).
//
// Hypothesis H0: the clutch carries nothing, so the zero-torque observer's innovations
// nu_i are white with covariance S. H1(tau, a, b): from tau on the clutch carries
// a + b (t - tau) (a step and a ramp: the torque at contact rises steeply, then with the
// pressure, and a ramp alone fitted to such a curve starts it early); through the
// driveline dynamics and the zero-torque filter's own response that adds
// a f(t_i - tau) + b g(t_i - tau) to the innovations, where the signatures f and g (one
// vector per sample) are computed once per shift from the filter's transition matrix and
// gain. For each candidate onset j, with u_m = (g_m, f_m) and w_i = S^-1 nu_i,
//   v_j = sum_i u_{i-j}' w_i,   D_j = sum_i u_{i-j}' S^-1 u_{i-j},
//   (b, a)_j = D_j^-1 v_j,      l_j = v_j' D_j^-1 v_j   (a >= 0, b >= 0, else the better
//                                                          of the two one-term fits);
// the onset is the j of the largest l_j (refined between samples by a parabola), and t23
// is declared once that l_j passes z^2 and the fitted rise is large.
//
// By default the step and the ramp are not free: the fill's contact has a shape, a fast
// rise as the piston meets the isolation spring, then the pressure's ramp,
//   T = A ((1 - exp(-s / tc)) + s / t_r),   tc ~6 ms, t_r ~45 ms (read off the plant's
//   clutch torque after contact on the nominal and x_free -10 % plants),
// and its signature q (by superposition of the step's) leaves one amplitude to fit:
// A_j = v_j / D_j, l_j = v_j^2 / D_j with v_j = sum_i q_{i-j}' w_i. With the step and the
// ramp free, the noise trades one against the other (a late step or an early ramp: t23
// p5/p95 -16/+12 ms over a campaign); with the shape known the onset is pinned as the
// Cramer-Rao bound's "slope known" case says (6 -> 3 ms sigma).
//
// Why not a hinge fitted to the free observer's torque (feedback.hpp): that estimate is
// smooth, so its samples are correlated and a hinge test on them finds onsets in the
// estimate's own wander; the innovations are white, so here the threshold means what it
// says. And the driveline's lag (the shaft mode, the converter) is in g, not in a
// calibrated constant.
//
// The declared onset is what the control acts on. For the shift's record (the adapter's
// evidence, the fill delay) the onset is found again when the torque phase ends, among the
// candidates near the declared one, with the samples that came after the declaration.
//
// Pure functions of explicit state; the caller owns the zero-torque observer.
#pragma once
#include <vector>

#include "clutch_hil/controller/driveline_observer.hpp"

namespace clutch_hil::controller {

struct OnsetGlrParams {
  // Samples: the longest onset-to-now span considered (and g's length). The test finds an
  // onset within ~30 ms; a longer window lets a ramp from far back explain a concave rise.
  int window = 25;
  // Threshold on sqrt(l): under H0 each l_j is chi-square with up to two degrees of freedom
  // (step and ramp), and the largest over a fill's samples and 25 candidates is the noise
  // level to clear: at 4.5 white noise passed once in 200 fills (OnsetGlr test).
  double z = 4.5;
  double rise_nm = 5.0;  // and the fitted rise b (t_now - tau) is at least this
  // t23 = onset - lag: the onset comes out late by this on the nine plants (a calibration of
  // what the model leaves out; detection test). 6 ms for the free step + ramp.
  double lag_s = 0.004;
  // The calibrated onset shape T = A ((1 - exp(-s / shape_tc_s)) + s / shape_ramp_s),
  // read off the plant's clutch torque after contact; shape_tc_s = 0: the free step + ramp.
  double shape_tc_s = 0.006;
  double shape_ramp_s = 0.045;
  // After the declaration, for the shift's record (the adapter's evidence), the onset is
  // found again among the candidates within refine_span_s of the declared one, each on the
  // `window` samples after it (onset_glr.cpp says why). At the declaration the candidates
  // near the contact have seen only the 20-40 ms since and the noise places the maximum
  // early: campaign t23 errors below -9 ms were all such, none a false alarm. Shape mode
  // only; 0: off.
  double refine_span_s = 0.020;
  double refine_lag_s = 0.004;   // the refined onset's calibrated lateness, as lag_s
};

struct OnsetGlrState {
  using Meas = Eigen::Matrix<double, DrivelineObserverState::kMeas, 1>;
  std::vector<Meas> ramp, step;  // g_m for a unit ramp (1 N m/s), f_m for a unit step (1 N m)
  std::vector<Eigen::Matrix2d> info;  // sum of u_m' S^-1 u_m over m < n (prefix sums)
  std::vector<Meas> shape;       // the calibrated shape's signature (shape mode)
  std::vector<double> shape_info;  // its prefix sums of q_m' S^-1 q_m
  Eigen::Matrix<double, DrivelineObserverState::kMeas, DrivelineObserverState::kMeas> s_inv;
  std::vector<double> t_s;       // sample times
  std::vector<Meas> w;           // S^-1 nu_i
  double dt_s = 0;
  double shape_tc_s = 0, shape_ramp_s = 0;  // 0: step + ramp
  bool ready = false;
  double onset_s = -1, slope_nmps = 0, step_nm = 0, llr = 0;  // best onset so far
  bool detected = false;
  double refined_s = -1;         // the onset found again after the declaration (-1: not yet)
};

// From the zero-torque observer at the start of the shift (after at least one step).
OnsetGlrState onset_glr_start(const DrivelineObserverState& zero_torque, const DrivelineCalibration& cal, double dt_s,
                              const OnsetGlrParams& p);
// Adds the zero-torque observer's innovation at t; updates the best onset and `detected`.
// Once detected, the onset is kept and the samples go to the refinement, which sets
// refined_s when every candidate has its full window.
void onset_glr_add(OnsetGlrState& s, double t_s, const DrivelineObserverState& zero_torque, const OnsetGlrParams& p);
// Whether the caller should keep feeding samples (detected, refinement on and not done).
bool onset_glr_refining(const OnsetGlrState& s, const OnsetGlrParams& p);
// The samples end (the torque phase is over): refine on what there is.
void onset_glr_refine_now(OnsetGlrState& s, const OnsetGlrParams& p);

}  // namespace clutch_hil::controller
