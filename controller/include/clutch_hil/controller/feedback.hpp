// Torque feedback (thesis section 3.1): the on-coming clutch torque computed from the
// output-shaft torque observer and the engine ECU's torque through the gear kinematics,
// and the detection of t23 (torque capacity gained) and t34 (piston fully stroked) from
// it, robust to the observer's noise and lag.
//
// By default the fill and torque phase take the clutch torque from the driveline observer
// (driveline_observer.hpp, which models what is frozen below) and t23 from the onset test
// (onset_glr.hpp); t34 from the off-going clutch's breakaway (breakaway_add, below) where
// the turbine torque is above the Region-3 ceiling. The balance, the hinge and the ceiling
// crossing here remain for the inertia phase's torque, for low-torque shifts, and as the
// configurable fallbacks (detector.driveline_observer, detector.t34_from_breakaway).
//
// Torque phase (off-going clutch still holding, turbine tied to the output in 1st):
//   T_os = r1 (T_t - J_t a_t) - (r1 - r2) T_onc - J_o a_o
//   =>  T_onc = (r1 (T_t - J_t a_t) - J_o a_o - T_os) / (r1 - r2)
// Inertia phase (off-going clutch released):  T_onc = (T_os + J_o a_o) / r2
// T_t from the converter's calibrated maps, as a TCU does: T_t = TR(SR) C(SR) w_e^2
// (capacity curve C(SR) = C0 (1 - SR^8)); no engine acceleration needed, which the 10 ms
// engine frames could not give. Near coupling that map is steep, so its value wanders by
// a few N m with the speed noise; through the fill (pedal held) the turbine torque hardly
// changes, so the caller freezes it at the start of the shift and removes the offset.
//
// Detection of t23: the clutch torque is zero until the piston meets the isolation
// spring, then rises (Region 3). A hinge y = c + b max(0, t - tau) is fitted by least
// squares to every sample since the fill started, for every candidate tau on the sample
// grid (refined between samples by a parabola through the residuals); t23 = tau - lag
// once the fitted rise b (t_now - tau) is both large (rise_nm) and significant (the hinge
// explains z^2 noise variances more than a constant). The offset c is the estimate's
// tare from then on. A level threshold cannot do this: Region 3 lifts the torque by tens
// of N m per second, so a threshold above the noise is crossed 50-150 ms after t23.
// Detection of t34: at x = 0 the plates carry the isolation spring's full force, so the
// torque crosses the Region-3 ceiling mu(slip) R N K_is x_free (slip-dependent friction
// from the clutch's calibrated curve); the crossing is interpolated on a line fitted to
// the samples around it, and lag compensated.
#pragma once
#include <cstddef>
#include <deque>
#include <vector>

namespace clutch_hil::controller {

struct DrivelineCalibration {
  double ratio_1 = 4.0, ratio_2 = 2.3, final_drive = 3.2;
  double engine_inertia_kgm2 = 0.20, turbine_inertia_kgm2 = 0.06, output_inertia_kgm2 = 0.05;
  double shaft_stiffness_nmprad = 1200.0;  // lumped output shaft to the wheels, at the output
  double shaft_damping_nmsprad = 12.0;
  double vehicle_inertia_kgm2 = 185.0;     // vehicle mass times the wheel radius squared, at the wheels
  double tc_stall_torque_ratio = 2.0, tc_coupling_sr = 0.88;
  double tc_capacity_nms2 = 3.6e-3;
  // Without the driveline observer (driveline_observer.hpp), which models it: the rise of
  // the turbine torque per N m of on-coming clutch drag in the torque phase (the
  // converter answering the turbine's slip against the engine); calibrated. It is not
  // quasi-static: T_t rises ~0.2 N m per N m at first and relaxes as the engine slows, so
  // its value depends on how long the drag has acted: 0.12 over a 0.3 s crawling fill,
  // 0.06 with the shaper's default (position-domain) boost end.
  double converter_feedback = 0.06;
};

double converter_torque_ratio(const DrivelineCalibration& c, double speed_ratio);
double pump_torque_nm(const DrivelineCalibration& c, double engine_radps, double turbine_radps);
double turbine_torque_nm(const DrivelineCalibration& c, double engine_radps, double turbine_radps);
// The engine's speed one step of dt on: J_e w_e' = T_e - T_p(w_e, w_t) (explicit Euler: the
// engine's own time constant against the pump, J_e / (dT_p/dw_e) ~ 60 ms, is far above a tick).
double engine_speed_step_radps(const DrivelineCalibration& c, double engine_radps, double turbine_radps,
                               double engine_torque_nm, double dt_s);
double onc_torque_torque_phase_nm(const DrivelineCalibration& c, double turbine_torque_nm, double turbine_accel,
                                  double output_accel, double output_shaft_torque_nm);
double onc_torque_inertia_phase_nm(const DrivelineCalibration& c, double output_accel, double output_shaft_torque_nm);

struct DetectorParams {
  double rise_nm = 5.0;        // t23: the fitted rise needed at the current sample
  double z = 6.0;              // t23: significance of the hinge against a constant
  // t34: the observer chain's lag less the estimate's lead in the inertia phase (the
  // off-going clutch vents slower than its modelled decay, so its residual torque reads as
  // on-coming torque and the ceiling is crossed early); calibrated on the rig. Net < 0:
  // 26 ms with the off-going torque at the hand-over from the driveline observer (it sees
  // the converter's answer, so it takes less off than the quasi-static guess, which
  // needed 11 ms).
  double lag_s = -0.026;
  // t23 by the hinge (without the driveline observer, or where the onset test ended
  // without an onset): the hinge sits late on the start of Region 3 (its first N m are
  // under the noise, and the output shaft answers the clutch's drag through the converter
  // and the shaft),
  // by this much on the nominal plant with the default boost end and torque phase
  // (calibrated on the rig against a pressure transducer, as the t34 lag). It depends on
  // how the piston meets the isolation spring and on how steeply the torque phase then
  // ramps: 60 ms after a pressure-domain boost end (a slow crawl), 23 ms with a 150 ms
  // torque phase.
  double t23_lag_s = 0.042;
  // t23 from the hinge on the torque estimate (false: the caller sets t23_s and the tare,
  // from the onset test of onset_glr.hpp, and the detector only records samples until then).
  bool t23_from_hinge = true;
  // t34 from the ceiling crossing (false: the caller sets t34_s, from the off-going
  // clutch's breakaway; see breakaway_add).
  bool t34_from_ceiling = true;
  int average = 5;             // t34: samples averaged before comparing with the ceiling
  double ceiling_margin_nm = 3.0;  // t34: the average must pass the ceiling by this much
  int crossing_fit = 12;       // t34: samples of the line through the crossing
  // t34 read on the torque phase's own samples (a torque phase run on to the plates,
  // ClosedLoopParams::torque_phase_to_plates_nm): the driveline observer's lag alone, no
  // off-going residual in the estimate. Calibrated on the rig (40 % pedal campaigns, 9 x 25
  // runs): with 3 ms the plants' median reads are +0.9..+4.9 ms (signed), but -2.2 and -4.3
  // on K_is +10 % and x_free +10 %, whose true ceilings are above the calibrated one (and
  // crossed later); 5.5 ms centred the nominal plant (-0.6) but moved those two further
  // (pooled |error| p95 8.9 against 7.2 ms, 207 against 214 runs converged). The plants'
  // spread is the calibrated ceiling's, not the lag's.
  double torque_phase_lag_s = 0.003;
};

// t34 by the off-going clutch's breakaway. In Region 3 the on-coming clutch can carry at
// most its ceiling mu R N K_is x_free; where the turbine torque is above that, the
// off-going clutch must hold the rest until the piston reaches the plates, and lets go
// within a millisecond of t34 (0.4-1.1 ms on all nine plants). Its breakaway is the onset
// of the slip w_t - r1 w_o, hundreds of rad/s^2 steep, from two speed sensors: found by a
// hinge on the slip, it needs neither the torque estimate nor the calibrated x_free and
// K_is (which the ceiling does, 10 % off on the x_free +-10 % plants).
struct BreakawayParams {
  double rise_radps = 4.0;  // the fitted slip at the current sample
  double z = 6.0;           // significance of the hinge against a constant
  // Once found, the hinge is refitted for this many more samples, then t34 is set: at the
  // first sign the fit has only a couple of samples of the rise to place the corner with,
  // and later the slip levels off (the ratio loop takes it), which a ramp fits early.
  int settle_samples = 3;
  // Used only where the turbine torque exceeds the calibrated ceiling by this fraction
  // (the ceiling's own tolerance): below it the clutch may take over in Region 3.
  double ceiling_margin = 0.05;
  // Below that margin a breakaway at least this steep (its hinge's slope) still decides t34,
  // over the ceiling crossing even if that came first (0: off, the ceiling crossing
  // decides). A clutch let go at the plates releases the turbine against the on-coming
  // clutch's jump to Region 4 (~1000 rad/s^2 in the slip's first ~8 ms); one the on-coming
  // clutch takes over in Region 3 lets go at the small excess of its capacity over the
  // turbine torque, and slowly. Campaigns across pedals (controller/README.md, session 18):
  // at 20 % pedal the ceiling crossing read t34 49-58 ms late (p95) and 3 of 225 runs
  // converged against the truth; with 500 rad/s^2, p95 1.1-1.5 ms and 222. At 25 % it
  // decides the 2-3 % of shifts whose estimate fell short of the margin, at no cost seen
  // (session 17). At 15 % on K_is +10 % and x_free +10 %, whose higher Region-3 ceilings
  // let the on-coming clutch take over before the plates, the off-going clutch lets go
  // slowly first; breakaway_watch_add looks past that to the plates (session 19).
  double steep_radps2 = 500.0;
  // breakaway_watch_add: a breakaway less than this many times steep_radps2 is held while
  // the watch looks on for recheck_s past its corner for a kink this many times steeper
  // than the slip before it (a creep's slope, ~300-500 rad/s^2, is fitted from a few
  // samples at first: 12 of 40 synthetic 450 rad/s^2 creeps read above 500).
  double clearly_steep = 2.0;
  double recheck_s = 0.040;
  bool look_past = true;  // false: the watch stops at the first breakaway, steep or not
};
struct BreakawayState {
  std::vector<double> t_s, slip_radps;  // -(w_t - r1 w_o) since the inertia phase began
  int seen_samples = -1;                // since the onset became significant (-1: not yet)
  double t34_s = -1;
  double slope_radps2 = 0;              // the hinge's rise when t34_s was set
  // breakaway_watch_add only: a slow breakaway found before (-1: none yet), and the first
  // sample of the kink fit that looks past it for the steep one.
  double slow_t34_s = -1;
  std::size_t kink_from = 0;
  bool provisional = false;  // t34_s is a steep one held while the watch looks on past it
  double provisional_until_s = -1;
  bool stopped = false;      // look_past off: the first breakaway was slow, and that is all
  double kink_steepest_radps2 = 0;  // the kink's steepest a + b while it settled
};
// Adds one sample of the off-going clutch's slip (w_t - r1 w_o); sets t34_s once found.
void breakaway_add(BreakawayState& s, double t_s, double ofg_slip_radps, const BreakawayParams& p);
// The same where only a steep breakaway (BreakawayParams::steep_radps2) marks t34, the
// turbine torque being below the ceiling's margin: t34_s is set only by a steep one. A slow
// breakaway found first is where the off-going clutch, tied up against an on-coming clutch
// that took the turbine torque in Region 3, let go at its venting capacity; its slip then
// creeps (~400 rad/s^2) until the plates, where the on-coming clutch's jump to Region 4
// steepens it ten-fold (traced at 15 % pedal on K_is +10 % and x_free +10 %: the creep from
// 20-25 ms before t34, then 3500-6000 rad/s^2). Past a slow one the watch fits a kink,
// y = c + a (t - t0) + b max(0, t - tau), on the samples since its corner, and takes tau
// once the kink is significant against the line and a + b is steep (else it looks past
// that one in turn). Steep is judged by the steepest a + b over the samples the kink took
// to settle: past the plates the ratio loop takes the slip back (it overshoots, traced at
// 15 % with the speed change's feed-forward: -9 -> -35 rad/s in 6 ms, then back to -12
// over 20 ms), and a + b fitted over a window that runs on into that recovery falls from
// ~4300 to ~1700 rad/s^2 in the three samples the kink settles over.
void breakaway_watch_add(BreakawayState& s, double t_s, double ofg_slip_radps, const BreakawayParams& p);

struct KinkFit {
  bool ok = false;
  double tau_s = 0, offset = 0, slope_before = 0, slope_after = 0, sse = 0, sse_line = 0;
};
// Least-squares kink y = c + a (t - t0) + b max(0, t - tau) over the samples from `from`
// on, best tau on their grid (b > 0), refined between samples as fit_hinge's; sse_line is
// the straight line's (b = 0).
KinkFit fit_kink(const std::vector<double>& t, const std::vector<double>& y, std::size_t from);

// Per-shift detector of t23 and t34 from (t, clutch torque estimate) samples.
struct DetectorState {
  std::vector<double> t_s, torque_nm;  // raw samples since the fill started
  std::deque<double> window;
  double t23_s = -1, t34_s = -1;
  double offset_nm = 0;                // hinge offset c at t23: the tare
};

struct HingeFit {
  bool ok = false;
  double tau_s = 0, offset = 0, slope = 0, sse = 0, sse_const = 0;
};
// Least-squares hinge y = c + b max(0, t - tau) over (t, y), best tau (b > 0).
HingeFit fit_hinge(const std::vector<double>& t, const std::vector<double>& y);

void detector_reset(DetectorState& s);
// Where the line through the last crossing_fit samples (tare removed) crosses `ceiling_nm`,
// clamped to those samples' span; now_s where the line does not rise.
double ceiling_crossing_s(const DetectorState& s, double ceiling_nm, double now_s, const DetectorParams& p);
// Adds one sample (torque without tare); `ceiling_nm` is the Region-3 ceiling at the
// current slip. Sets t23_s / t34_s once each is detected (times lag-compensated).
void detector_add(DetectorState& s, double t_s, double torque_nm, double ceiling_nm, const DetectorParams& p);

}  // namespace clutch_hil::controller
