// Open-loop shaper of Regions 1-2, theta1 = {eps_s, P_s, s2} (thesis section 3.4).
//
// Boost: the boost pressure is commanded until the earliest of
//   lower limit: the estimated pressure is within eps_s of the estimated stroke pressure
//                (the model pressure where the clutch gains capacity, at x_free), or
//   upper limit: t23 detected from torque, or the model's t23 reached, or
//   (beyond the thesis) the boost cap: learned from the detected contacts, or before any,
//   the calibrated first fill time (ShaperParams::first_boost_cap_s).
// Stroke: P_s + s2 (t - t_boost_end) until torque capacity (t23 or model t23); after a
// boost the first fill time ended, at least the approach pressure, and for at most the
// approach's fill time.
// Stroke-pressure learning (3.4.2): P_s is commanded deliberately low; when the model's
// piston reverses (under-stroke), P_s is raised within the shift until it moves forward
// again; the converged values of several shifts are averaged into the learned P_s.
// A fixed calibrated strategy (boost time and P_s constants, section 3.2) is the baseline.
#pragma once
#include <vector>

#include "clutch_hil/controller/estimator.hpp"

namespace clutch_hil::controller {

struct Theta1 {
  double eps_s_pa = 3e3;
  double p_s_pa = 112e3;
  double s2_paps = 60e3;
  // Beyond the thesis: an upper limit on the boost learned from where the contact was
  // detected (learn_boost_cap); s from the fill's start, < 0: none yet.
  double boost_cap_s = -1;
  // Beyond the thesis: the model's t34 held on the last shift (within
  // ClosedLoopParams::region3_drive_trust_s of the detected one), so this shift may drive
  // the piston through Region 3 until the model says it is at the plates (closed_loop.hpp).
  bool region3_drive = false;
  // Beyond the thesis: the Region-3 drive's margin learned on this plant (Pa; < 0: none
  // yet, the configured ClosedLoopParams::region3_drive_pa, which also bounds it).
  double region3_drive_margin_pa = -1;
};

struct ShaperParams {
  bool adaptive = true;            // false: the calibrated baseline strategy
  double boost_pa = 600e3;
  double boost_max_s = 0.25;       // safety cap on the dynamic boost
  double baseline_boost_s = 0.100; // baseline: calibrated boost time
  double baseline_p_s_pa = 140e3;  // baseline: calibrated stroke pressure
  // Baseline: the calibrated fill time, from the shift's start to where the torque phase's
  // slope begins because the clutch is expected to carry torque by then (thesis 2.2.2 /
  // 3.2: up to there the typical strategy is all open loop). Set to the nominal plant's
  // contact under the baseline's boost and stroke pressure (0.153-0.162 s over seeds).
  // 0: wait for the detected t23 instead; on the baseline's soft contact at 140 kPa the
  // onset test reads it 15-170 ms late (the onset's shape is calibrated on the adaptive
  // shaper's contact), which is a detector's limit, not the production strategy's.
  double baseline_fill_s = 0.160;
  double undershoot_pa = 10e3;     // learning: P_s starts this far below the learned value
  double raise_paps = 400e3;       // learning: raise rate while the piston reverses
  int average_shifts = 5;          // learned P_s = mean of this many converged values
  bool learn_p_s = true;
  // Lower limit in the piston-position domain (section 3.4.1 allows either): the boost
  // ends once the model piston is within this fraction of the stroke of x_free (0: the
  // pressure-domain eps_s instead). The pressure domain ends the boost as soon as Region 2
  // begins here (the return spring's pressure changes by only ~10 % over the stroke), so
  // the piston then crawls the whole stroke at P_s: fill 0.3 s. Within 5 % of x_free the
  // piston meets the isolation spring in the same state every shift, so the torque onset
  // is sharp and alike on all nine plants: t23 detection p50 5 ms / p95 19 ms against the
  // plant's truth (9 plants x 6 shifts), against 12 / 42 ms with the pressure domain.
  double boost_end_x_fraction = 0.05;
  // The boost must end before the contact: a boost still on at the contact drives the
  // piston through Region 3 at boost pressure, and the dip grows ~1 N m per ms of it
  // (x_max -10 %, traced: +26 ms of over-boost 73 N m, +10 ms 55, 0 ms 47, -2 ms 46). A
  // model whose K1/K2 split is off ends it late, and stays so while the two event times
  // agree with it (the detected t23 moves with the contact's hardness). So the boost is
  // also limited to the median of the last boost_cap_shifts detected contacts (as
  // declared in the loop), less boost_cap_lead_s: evidence the model does not enter. The
  // lead is negative: a learned boost ends ~4 ms before the detected contact, so a cap
  // 2 ms after it binds only on an over-boost and leaves the fill profile the onset's shape
  // is calibrated on alone. (A cap 4 ms before the contact bound on learned shifts too,
  // their onsets then read badly: campaign t23 p95 up to 90 ms, 222/225 converged.)
  // Before any contact has been seen (no cap learned yet: the first shift, or the first
  // after the learned state was lost) the cap is this calibrated fill time instead, and
  // where it, not the model, ends the boost, the stroke stage approaches the contact at
  // approach_pa instead of the stroke pressure (beyond the thesis). Why: the first shift's
  // model may be far off, and a slow one keeps the boost on past the contact until the
  // contact is detected (~25 ms later, sensor-limited), driving the piston into the plates at
  // boost pressure: campaign first-shift dips of 72-96 N m against the baseline's worst
  // 46-56. 115 ms is the nominal plant's contact under this boost less ~8 ms (the
  // earliest of the nine plants, x_max -10 %, is at 112). approach_pa is just above the
  // pressure at the plates (~190 kPa here), so the piston closes the gap and crosses Region
  // 3 at a moderate push but cannot be driven hard into the plates before the contact is
  // declared; the stroke pressure instead (~100 kPa) crawls, and the onset test reads such a
  // creep 15-170 ms late. Measured (controller/README.md, session 10): cap 110 / 112 / 115
  // ms with 200 kPa, 110 with 215 kPa; 115 / 200 kept every plant's convergence. 0: off;
  // learn_boost_cap false turns both caps off (the first fill time is the cap's start).
  double first_boost_cap_s = 0.115;
  double approach_pa = 200e3;
  // The approach's fill ends by the clock this long after the boost (or at the detected or
  // modelled t23 if sooner), as the calibrated baseline's does (thesis 2.2.2 / 3.2): the
  // onset test reads the approach's soft contact ~44 ms late, and the torque phase (with
  // the off-going clutch's release) waited for it while Region 3 crawled at the approach
  // pressure: first-shift dips ~57 N m. By the clock the torque phase begins about at the
  // contact and its law takes the piston on (traced, nominal, K1 = K2 = 0.5 x: 57.7 ->
  // 47.6 N m; 10 / 15 / 20 ms: 47.6 / 48.6 / 50.0). 0: wait for t23.
  double approach_fill_s = 0.010;
  bool learn_boost_cap = true;
  int boost_cap_shifts = 3;
  double boost_cap_lead_s = -0.002;
};

enum class ShaperStage { kBoost, kStroke, kDone };

struct ShaperState {
  ShaperStage stage = ShaperStage::kBoost;
  double start_s = 0, boost_end_s = -1;
  bool approach = false;           // the first shift's cap ended the boost: approach_pa follows
  double p_s_cmd_pa = 0;           // stroke pressure commanded in this shift
  bool reversed_seen = false;
  double converged_p_s_pa = -1;    // this shift's converged stroke pressure (learning)
  int forward_ticks = 0;
};

ShaperState shaper_start(double t_s);
// The ONC command of Regions 1-2 at time t (control tick dt); advances the stage.
double shaper_command(ShaperState& s, const EstimatorState& est, const ClutchModelParams& model, bool t23_detected,
                      double t_s, double dt_s, const Theta1& th, const ShaperParams& p);
// The estimated stroke pressure: model pressure at x_free (where capacity starts).
double estimated_stroke_pressure_pa(const ClutchModelParams& model);
// theta0 has moved: the under-stroke technique finds the model's stroke pressure (its piston
// reverses where the model's springs outweigh the command), so the learned value and its
// samples belong to the old theta0. P_s restarts at the new model's, samples cleared. With
// the position-domain boost end the stroke stage lasts 5-10 ms, too short for a reversal
// to be raised out of (10 kPa below at 400 kPa/s: 25 ms): P_s then follows theta0 alone,
// and so F0 from the inertia phase is what puts it right on a plant whose F0 is not
// calibrated.
Theta1 follow_theta0(const Theta1& th, std::vector<double>& samples, const ClutchModelParams& model);
// After a shift: fold its converged value into theta1.P_s (average of recent shifts).
Theta1 learn_stroke_pressure(const Theta1& th, std::vector<double>& samples, const ShaperState& s, const ShaperParams& p);
// The boost cap after a shift whose contact was detected at t23_s (s from the fill start;
// < 0: not detected, nothing learned): the median of the last boost_cap_shifts such
// times, less the lead. `samples` is the history (kept by the caller, stored).
Theta1 learn_boost_cap(const Theta1& th, std::vector<double>& samples, double t23_s, const ShaperParams& p);

}  // namespace clutch_hil::controller
