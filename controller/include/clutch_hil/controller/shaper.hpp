// Open-loop shaper of Regions 1-2, theta1 = {eps_s, P_s, s2} (thesis section 3.4).
//
// Boost: the boost pressure is commanded until the earliest of
//   lower limit: the estimated pressure is within eps_s of the estimated stroke pressure
//                (the model pressure where the clutch gains capacity, at x_free), or
//   upper limit: t23 detected from torque, or the model's t23 reached, or
//   (beyond the thesis) the boost cap: learned from the detected contacts, or before any,
//   the calibrated first fill time (ShaperParams::first_boost_cap_s).
// Stroke: P_s + s2 (t - t_boost_end) until torque capacity (t23 or model t23), for at most
// stroke_max_s; after a boost the first fill time ended, at least the approach pressure,
// and for at most the approach's fill time.
// Stroke-pressure learning (3.4.2): P_s is commanded deliberately low; when the model's
// piston reverses (under-stroke), P_s is raised within the shift until it moves forward
// again; the converged values of several shifts are averaged into the learned P_s.
// A fixed calibrated strategy (boost time and P_s constants, section 3.2) is the baseline.
#pragma once
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include "clutch_hil/controller/estimator.hpp"

namespace clutch_hil::controller {

inline constexpr size_t kRegion3DriveCells = 32;

// Beyond the thesis: one cell of the Region-3 drive's adaptive table over the oil
// (learn_region3_drive, shift_controller.hpp), as a TCU keeps its adaptive values per oil
// temperature: what the last shift in this oil taught.
struct Region3DriveCell {
  // The oil of the last shift that taught the cell, degC; the cell answers for shifts in oil
  // within ClosedLoopParams::region3_drive_oil_band_c of it (NaN: any oil, a cell read from
  // a file written before the oil was kept).
  double oil_c = std::numeric_limits<double>::quiet_NaN();
  // That shift's model t34 held (within ClosedLoopParams::region3_drive_trust_s of the
  // detected one), so a shift in this oil may drive the piston through Region 3 until the
  // model says it is at the plates (closed_loop.hpp).
  bool trusted = false;
  // The drive's margin learned in this oil (Pa; < 0: none yet, the configured
  // ClosedLoopParams::region3_drive_pa, which also bounds it).
  double margin_pa = -1;
  // Driven shifts in a row in this oil whose plates came before the model said (more than
  // the trust): the margin steps down once ClosedLoopParams::region3_drive_confirm have.
  int early_misses = 0;
  bool operator==(const Region3DriveCell& o) const {
    return trusted == o.trusted && margin_pa == o.margin_pa && early_misses == o.early_misses &&
           (oil_c == o.oil_c || (std::isnan(oil_c) && std::isnan(o.oil_c)));
  }
};

struct Theta1 {
  double eps_s_pa = 3e3;
  double p_s_pa = 112e3;
  double s2_paps = 60e3;
  // Beyond the thesis: an upper limit on the boost learned from where the contact was
  // detected (learn_boost_cap); s from the fill's start, < 0: none yet.
  double boost_cap_s = -1;
  // The Region-3 drive's cells, more than ClosedLoopParams::region3_drive_cell_c apart, the
  // most recently taught last (at most kRegion3DriveCells).
  std::vector<Region3DriveCell> region3_drive_cells;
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
  // 46-56. 105 ms leaves the VFS's 5 ms delay before the earliest contact under this boost
  // of the plant family (x_max -10 %, at 112 ms; nominal 123), so the chamber is off boost
  // pressure when the piston gets there: at 110 ms half of x_max -10 %'s first shifts met
  // the contact at boost pressure (first-shift median 48.3 N m against the baseline's
  // 46.2; 46.0 at 105), and at 115 a slow model over-boosted it by ~3 ms (p90 60.5 N m).
  // The later contacts then come further after the cap (x_free -10 %: 34 ms), which the
  // torque phase's PI must not wind up against (ClosedLoopParams::
  // torque_pi_waits_for_contact, after_approach); without that, at 105 ms x_free -10 %'s
  // first-shift median was 2.0 N m deeper than the baseline's (0.5 at 110; full campaigns,
  // controller/README.md, sessions 11-13). approach_pa is just above the
  // pressure at the plates (~190 kPa here), so the piston closes the gap and crosses Region
  // 3 at a moderate push but cannot be driven hard into the plates before the contact is
  // declared; the stroke pressure instead (~100 kPa) crawls, and the onset test reads such a
  // creep 15-170 ms late. Measured (controller/README.md, sessions 10-11): cap 110 / 112 /
  // 115 ms with 200 kPa, 110 with 215 kPa; with the approach's fill clock-ended, 110 / 200
  // kept every plant's convergence (224/225, 225/225 against the truth). 0: off;
  // learn_boost_cap false turns both caps off (the first fill time is the cap's start).
  double first_boost_cap_s = 0.105;
  double approach_pa = 200e3;
  // The approach's fill ends by the clock this long after the boost (or at the detected or
  // modelled t23 if sooner), as the calibrated baseline's does (thesis 2.2.2 / 3.2): the
  // onset test reads the approach's soft contact ~44 ms late, and the torque phase (with
  // the off-going clutch's release) waited for it while Region 3 crawled at the approach
  // pressure: first-shift dips ~57 N m. By the clock the torque phase begins about at the
  // contact and its law takes the piston on (traced, nominal, K1 = K2 = 0.5 x: 57.7 ->
  // 47.6 N m; 10 / 15 / 20 ms: 47.6 / 48.6 / 50.0). 0: wait for t23.
  double approach_fill_s = 0.010;
  // The adaptive stroke stage's longest wait for torque capacity (the detected or the
  // modelled t23) after the boost; past it the approach follows, as on a first fill (at
  // least approach_pa for approach_fill_s, then the torque phase with that floor under its
  // law), whose contacts read well. Why: a model-ended boost 10-20 ms short of the contact
  // leaves the piston at the stroke pressure, just onto the isolation spring (~6 N m),
  // where neither the model's t23 nor the onset test comes (traced, nominal, shift 23 of a
  // calibrated start: contact at 0.124 s, t23 declared at 0.186, Region 3 crawled to t34 at
  // 0.307, shift 0.596 s; 0.3 % of the campaign's shifts were read 90-300 ms late so, 4 of
  // 6750 with the bound). A learned fill waits 4 ms for its declared contact at the
  // median, 20 ms at p99. Without an approach pressure the fill ends by the clock there.
  // 0: wait for t23.
  double stroke_max_s = 0.025;
  bool learn_boost_cap = true;
  int boost_cap_shifts = 3;
  double boost_cap_lead_s = -0.002;
  // A shift whose model ended the boost more than this before the declared contact teaches
  // the cap nothing: its piston crawled to the contact at the stroke pressure, which says
  // only that the boost would have reached it sooner, by an unknown amount. Such a contact
  // is the first shift of a fast model (boost ended at 84-104 ms, contact declared 23-100
  // ms later, campaign p5 / median), and as the second shift's cap it was 29 ms late at the
  // median, while the adapter's first step had often made the model slow: 41 of 108 such
  // second shifts over-boosted by more than 3 ms. A learned boost ends 4 ms before its
  // declared contact at the median, 20 ms at p99. Without a sample the next shift keeps
  // the previous cap (or the first fill time). Shifts the cap (not the model) ended always
  // teach, so a cap that came too early can grow back. 0: every shift teaches.
  double boost_cap_crawl_s = 0.020;
  // A contact reached under the first fill's approach (after the first fill time ended the
  // boost) teaches the cap as the boost's contact it stands for: the piston's travel after
  // the boost reached the chamber (its end plus the VFS delay, model.delay_s) took longer
  // at the approach pressure than under the boost by the model's flow ratio
  // r = Q(P_boost - P_s) / Q(P_approach - P_s), Q = K1 dP + K2 sqrt(dP) (2.9), and the sample
  // is t_end + (t23 - t_end) / r. r depends on the model's K1/K2 split, not its scale
  // (2.3 for K2 alone, 5.5 for K1 alone, 3.4 calibrated, P_s 110.5 kPa). Why: the approach's contact came
  // 3-29 ms after the boost's would have (the nine plants' contacts under a continued boost
  // 112-134 ms, after a 110 ms first fill and the approach 112-155 ms), and taken as it was
  // it let a still-slow model's second boost run 7-15 ms past the contact: the campaign's
  // second shifts were most of the shifts beyond the baseline's worst. r reads the
  // measured stretch (1.4-2.2, the chamber's pressure falls from the boost's with a lag) as
  // longer, so the sample comes early: an early cap grows back on the cap-ended boosts that
  // follow, a late one drives the piston into the plates. false: the contact as declared.
  bool boost_cap_from_approach = true;
  // Beyond the thesis: the boost cap and the first fill time are times at the model's
  // reference oil temperature (ClutchModelParams::region1_ref_temp_c), and a shift at
  // another temperature uses them scaled by the model's boost fill time there over that at
  // the reference (boost_cap_temperature_scale); each contact the cap learns from is
  // referred back by the same factor. Why: the cap is the median of the last three
  // contacts, so after shifts in hot oil (contacts 91 ms at 110 degC against 123 at 80 on
  // the nominal plant) it ended an 80 degC boost ~30 ms short of its contact, and the
  // stroke stage went overdue; cold, a cap learned warm would do the same. At the reference
  // temperature the factor is exactly 1. false: the times as they are at any temperature.
  bool cap_follows_temperature = true;
};

enum class ShaperStage { kBoost, kStroke, kDone };

struct ShaperState {
  ShaperStage stage = ShaperStage::kBoost;
  double start_s = 0, boost_end_s = -1;
  bool approach = false;           // the first fill time ended the boost, or the stroke stage was overdue
  bool model_ended = false;        // the lower limit (the model's piston near x_free) ended the boost
  bool overdue = false;            // stroke_max_s passed without torque capacity: the approach followed
  double approach_start_s = -1;    // where the approach began (the boost's end, or overdue)
  double oil_temp_c = 80;          // the oil at the shift's start, degC
  double cap_scale = 1;            // the caps' temperature factor (boost_cap_temperature_scale)
  double p_s_cmd_pa = 0;           // stroke pressure commanded in this shift
  bool reversed_seen = false;
  double converged_p_s_pa = -1;    // this shift's converged stroke pressure (learning)
  int forward_ticks = 0;
};

// A fill starting at t_s with the oil at oil_temp_c; its caps scaled for that temperature.
ShaperState shaper_start(double t_s, double oil_temp_c, const ClutchModelParams& model, const ShaperParams& p,
                         double dt_s);
// The model's time from the fill's start to its t23 under the boost pressure held, at this
// oil temperature and control period (s; < 0: not reached within boost_max_s).
double model_boost_contact_s(const ClutchModelParams& model, const ShaperParams& p, double oil_temp_c, double dt_s);
// The factor the boost cap and the first fill time take at this oil temperature: the model's
// boost contact there over that at its reference temperature; 1 when cap_follows_temperature
// is off or the model reaches no contact under the boost.
double boost_cap_temperature_scale(const ClutchModelParams& model, const ShaperParams& p, double oil_temp_c, double dt_s);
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
// < 0: not detected, nothing learned) with the fill `s`: the median of the last
// boost_cap_shifts such times, less the lead; nothing learned from a model-ended boost
// followed by a crawl (boost_cap_crawl_s); a contact under the first fill's approach taken
// as the boost's it stands for, through `model`'s flows (boost_cap_from_approach); each
// sample referred to the reference temperature by the fill's cap_scale.
// `samples` is the history (kept by the caller, stored).
Theta1 learn_boost_cap(const Theta1& th, std::vector<double>& samples, const ShaperState& s, double t23_s,
                       const ClutchModelParams& model, const ShaperParams& p);
// The flow ratio of an approach's contact to a boost's (boost_cap_from_approach): the
// model's fill flow at the boost's pressure drop over that at the approach's, both above
// the estimated stroke pressure, at this oil temperature; 1 where the approach is not above it.
double boost_to_approach_flow_ratio(const ClutchModelParams& model, const ShaperParams& p, double oil_temp_c);

}  // namespace clutch_hil::controller
