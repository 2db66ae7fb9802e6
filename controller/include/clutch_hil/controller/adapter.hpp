// Slow adapter of theta0 = {K1, K2, F0, L2} every n shifts (thesis section 3.3):
//   e = (e_t23, e_t34) = model times - detected times            (3.7)-(3.8)
//   Delta e = J Delta u, J learned row by row (Kalman / RLS / LMS)  (3.14), (3.18)-(3.24)
//   Delta u = argmin || J Delta u + e ||^2 + lambda || Delta u ||^2 within the physical
//             bounds and a step limit: a bounded least-squares problem (3.16)/(3.26),
//             solved by the active-set BVLS of bvls.hpp (the damping rows are the I of H).
// u is theta0 relative to its calibration (dimensionless), so J is in seconds per unit.
// J starts from finite differences of the model itself, re-run on the last shift's
// command history, and is re-initialised the same way when adaptation stalls.
// Beyond the thesis (which left F0 unidentified): F0 from each shift's inertia phase
// (f0_identification.hpp), averaged over shifts; once identified, F0 is held out of the
// bounded least-squares step, which then moves K1 and K2 (and L2) alone. Also beyond it: e
// is the mean over a window of recent shifts, each re-evaluated at the current theta0
// (window_shifts), and an optional prior row pulls K1, K2 toward the calibration (k_prior_s),
// its weight cut where it would cost the fit more than k_prior_residual_s (the discrepancy
// principle). And beyond it: L2 = x_max - x_free, the Region-2 stroke (the piston's travel
// from rest to the plates' contact), adapted as theta0's fourth entry (adapt_stroke): the
// model's x_max moves, x_free and Region 3 stay as drawn.
#pragma once
#include <Eigen/Dense>
#include <vector>

#include "clutch_hil/controller/estimator.hpp"
#include "clutch_hil/controller/f0_identification.hpp"
#include "clutch_hil/controller/jacobian.hpp"

namespace clutch_hil::controller {

struct AdapterParams {
  int every_n_shifts = 1;
  Theta0 lo{0.25, 0.25, 0.8, 0.7};       // bounds, relative to the calibration
  Theta0 hi{4.0, 4.0, 1.25, 1.4};
  // With F0 identified and held the timing errors are fitted by K1 and K2 alone, along a
  // weak trade-off direction: a damping of 3e-3
  // (chosen while F0 was free) stalled runs a few ms off on x_free -10 % and x_max +10 %
  // (truth-converged 14 and 19 of 25); 1e-4 converges 25 of 25 against the truth on both.
  double damping = 1e-4;                 // lambda
  double max_step = 0.5;                 // per update, relative
  // Finite-difference perturbation, relative. On a shift's own commands the model's t23 can
  // sit near a cliff: the boost ended about where the model's piston met the contact, and a
  // model a few % slower misses the boost and crawls on at the stroke pressure. A step of
  // 0.05 reached over it (traced, x_max +10 %: dt23/dK2 -219 ms/unit against the local
  // -78, the 2 x 2 determinant of the wrong sign, so the step along the weak direction went
  // the wrong way); 0.01 stays on the local slope.
  double fd_step = 0.01;
  JacobianParams jacobian;
  double converged_s = 0.001;            // |e| below this on both: nothing to do
  int stall_updates = 3;                 // no improvement for this many: re-initialise J
  bool line_search = true;               // check each step on the model, halve it if worse
  // Detected times scatter by ~15 ms shift to shift (feedback.hpp), so a full step per
  // update chases the noise. With gain_decay = N > 0 the k-th step is scaled by
  // N / (N + k) (a stochastic-approximation gain: theta0 settles where the errors are zero
  // on average); 0 keeps the thesis's full steps. Reset with the Jacobian.
  double gain_decay = 0;
  bool identify_f0 = true;
  double f0_weight = 0.3;                // each shift's F0 joins the average with this weight
  // 0: F0 held at the identified value; > 0: the identified value enters the step as a
  // third measurement, its relative error weighed at this many seconds per unit.
  double f0_prior_s = 0;
  // Beyond the thesis, which steps on the last shift's errors alone: e is the mean, over the
  // last `window_shifts` shifts, of each shift's error re-evaluated at the current theta0
  // (the model re-run on that shift's commands against that shift's detected times). The
  // detected t23 scatters by ~5 ms shift to shift and the two times pin K1 against K2
  // only weakly (singular values ~125 and ~12 ms per unit on the nominal plant), so one
  // shift's noise moves theta0 along the weak direction by ~0.4; the window averages it
  // without the lag of averaging old errors (each is recomputed at the new theta0).
  // 1: the thesis's last-shift errors. 8 on the plant (campaign, 9 plants x 25 starts):
  // converged by the detected times 24 or 25 of 25 on every plant (last shift alone: 22-25).
  int window_shifts = 8;
  // The same two times leave a weak direction: along it the data move K1 and K2 by ~0.1 per
  // ms of detection bias, so runs from different initial conditions settle at different
  // points of one valley. A prior row per K, weight `k_prior_s` seconds per unit of
  // log(K / K_ref), pins that direction at the point nearest the reference (the factory
  // calibration) while the strong direction (~125 ms per unit) stays the data's. 0: none.
  // 5 ms/unit (campaign, 9 plants x 25 starts, with t23 refined for the record): converged
  // 225/225 as without it, K1 spread (max/min - 1) 33-118 % against 75-315 %, K2 18-50 %
  // against 29-122 %. Before the refinement the same weight cost convergence (x_free -10 %
  // 20/25); 10 ms/unit and more still do (x_max +10 % 19/25 at 10, 12/25 at 20).
  double k_prior_s = 0.005;
  // What the prior may cost the fit, s: where the step with it would leave the timing
  // errors (the window's, on the model at theta0 + step) more than this above those of the
  // step without it, its weight is halved, up to six times, then dropped. Where the data's
  // K1, K2 lie far from the reference along the weak direction, as where the model has the
  // stroke geometry wrong, the fixed weight left a bias (x_max +10 %, x_free -10 %: e_t23
  // -3 ms at 5 ms/unit; over 100 starts each 96 / 92 converged, 98 / 96 with the cut, the
  // 1 % fd_step and the estimator's t34 read in its sub-step together).
  // 0: the fixed weight k_prior_s.
  double k_prior_residual_s = 0.001;
  Eigen::Vector2d k_ref{0, 0};           // K1, K2 the prior pulls toward; 0: the state's calibration
  // Beyond the thesis: the Region-2 stroke L2 = x_max - x_free adapted with K1 and K2. The
  // two times do not tell a longer stroke from slower flow (both make t23 late), but they
  // weigh them differently: L2 delays t23 and t34 alike (Region 3 is as long as before),
  // the flow stretches Region 3 with Region 2. Without it, where the clutch's stroke is
  // not the drawing's (x_max +10 %, x_free -10 %), K1 and K2 made up for it, far from the
  // calibration along the weak direction, and the K prior's pull toward the calibration
  // left a bias (e_t23 -2.5 ms). false: L2 held at its calibration (the thesis's theta0).
  bool adapt_stroke = true;
  // Beyond the thesis: at one oil temperature the two times cannot tell K1 from K2 (the weak
  // direction above), but the model's K1 follows the oil's fluidity and K2 does not
  // (estimator.hpp), so shifts at different temperatures weigh them differently. With the
  // window holding shifts more than `temperature_group_c` apart, the step fits each
  // temperature group's mean error with that group's own Jacobian (finite differences of
  // the model on its shifts), rows weighted by the group's share of the window, instead of
  // the window's one mean error: the split the groups agree on. 0: the one mean always.
  // A window at one temperature is one group: the step is the one-mean step, to the bit.
  double temperature_group_c = 5.0;
};

// One shift kept for the window: its commands and its detected times (s from the fill start).
struct WindowShift {
  std::vector<double> cmd_pa;
  Eigen::Vector2d t_detected_s{0, 0};
  double dt_s = 0.002, oil_temp_c = 80;
};

struct AdapterState {
  // K1 [m^3/(s Pa)], K2 [m^3/(s Pa^0.5)], F0 [N], L2 = x_max - x_free [m]
  Theta0 calibration{1.76e-10, 1.01e-7, 920.0, 1.4e-3};
  Theta0 u{1, 1, 1, 1};                  // theta0 / calibration
  Theta0 u_prev{1, 1, 1, 1};
  Eigen::Vector2d e_prev{0, 0};
  bool has_prev = false;
  bool jacobian_ready = false;
  bool f0_identified = false;
  double f0_identified_u = 1;            // the identified F0 / calibration (running average)
  JacobianState jac;
  int updates = 0, stalled = 0, resets = 0;
  int gain_origin = 0;                   // update index where the gain schedule restarted
  double best_error_s = 1e9;
  std::vector<Eigen::Vector2d> pending;  // errors since the last update (every n shifts)
  Eigen::Matrix<int, kTheta0Size, 1> active = Eigen::Matrix<int, kTheta0Size, 1>::Zero();  // bounds active in the last step
  std::vector<WindowShift> window;       // the last window_shifts shifts (stored: store.hpp)
};

// Settings for detected times with a scatter of their own (the plant's torque feedback):
// the Jacobian from the model's finite differences is kept (error changes between noisy
// shifts say little about it), no stall re-initialisation or line search (both judge
// noisy errors), and a decaying gain (3 / (3 + k)).
AdapterParams noise_robust(AdapterParams p);

AdapterState initial_adapter_state(const ClutchModelParams& calibration);
// Writes theta0 into the model: K1, K2 (the fill's), F0, and x_max = x_free + L2.
void apply_theta0(const AdapterState& a, ClutchModelParams& m);

// Model t23 and t34 (s from the first command) on a command history at step dt.
Eigen::Vector2d model_event_times(const std::vector<double>& cmd_pa, double dt, double oil_temp_c, const ClutchModelParams& m);
// Central differences of the model's times in each entry of theta0 (L2's column zero
// unless with_stroke).
Theta0Jacobian finite_difference_jacobian(const std::vector<double>& cmd_pa, double dt, double oil_temp_c,
                                          const AdapterState& a, const ClutchModelParams& m, double step,
                                          bool with_stroke = true);

struct ShiftEvidence {
  Eigen::Vector2d e;                 // e_t23, e_t34, s
  std::vector<double> cmd_pa;        // the shift's ONC commands at dt
  double dt_s = 0.002, oil_temp_c = 80;
  F0Fit f0;                          // this shift's F0 from its inertia phase
};

// One shift's evidence; updates theta0 every n shifts. `m` is the controller's model,
// whose K1, K2, F0 are rewritten with the new theta0.
AdapterState adapter_update(const AdapterState& a, const ShiftEvidence& ev, ClutchModelParams& m, const AdapterParams& p);

}  // namespace clutch_hil::controller
