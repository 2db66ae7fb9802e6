// Closed-loop slopes theta2 = {s3, s4} (thesis section 3.2.1): PI loops on the torque-ratio
// change in the torque phase and on the speed-ratio change in the inertia phase.
//
// Torque phase: the on-coming clutch torque follows a ramp from 0 to the turbine torque
// over T_tp (the torque ratio going from 1st to 2nd); its pressure is the Region-4
// feed-forward P = (T / (mu R N) + F0) / A plus a PI on the torque error; the off-going
// clutch is commanded just above the torque it still has to carry, so there is neither
// tie-up (both holding) nor neutral (neither holding).
// Inertia phase: the speed ratio follows a ramp from ratio_1 to ratio_2 over T_ip; the
// pressure is the feed-forward of turbine torque plus the torque J_t (r1 - r2) w_o / T_sc
// that decelerates the turbine side over the speed change's own time T_sc (it begins only
// at the off-going clutch's breakaway), plus a PI on the speed-ratio error. Lock-up when
// the slip is small. Once the speed change is under way, the turbine torque in that
// feed-forward is the converter's along the change's plan (SpeedChangeFf::kConverter):
//   J_e w_e' = T_e - T_p(w_e, w_t,plan),   T_t = TR(w_t,plan / w_e) T_p(w_e, w_t,plan)
// with the engine's speed w_e predicted from the change's start (feedback.hpp's maps).
#pragma once

#include <optional>
#include <string_view>

namespace clutch_hil::controller {

// When the torque phase's PI integral waits for the detected contact (ClosedLoopParams).
enum class TorquePiWait { kNever, kAfterApproach, kAlways };
// "never", "after_approach", "always": the names in configs and in the campaign's records.
const char* to_string(TorquePiWait w);
std::optional<TorquePiWait> torque_pi_wait_named(std::string_view name);

// The turbine torque in the speed change's feed-forward (ClosedLoopParams::speed_change_ff).
enum class SpeedChangeFf { kFrozen, kConverter };
// "frozen", "converter": the names in configs and in the campaign's records.
const char* to_string(SpeedChangeFf f);
std::optional<SpeedChangeFf> speed_change_ff_named(std::string_view name);

// Region-4 capacity T = mu(slip) R N (P A - F0), with the friction material's calibrated
// curve mu(slip) = mu + mu_slope tanh(|slip| / slip_ref) (from its bench test).
struct ClutchTorqueMap {
  double mu = 0.12, radius_m = 0.075, area_m2 = 0.008, f0_n = 920;
  int faces = 6;
  double mu_slope = 0.03, slip_ref_radps = 20.0;
  double mu_at(double slip_radps) const;
  // Pressure for a torque at a slip (the map's default slip: a slipping clutch).
  double pressure_for(double torque_nm, double slip_radps = 1e3) const;
};

struct ClosedLoopParams {
  // The on-coming torque's ramp; the off-going clutch is released at its end. In Region 3
  // the clutch cannot follow it (its torque is the isolation spring's, ~40 N m at most,
  // until the piston reaches the plates): the ramp sets how hard the PI drives the piston
  // through Region 3, and the hand-over ends at t34. Measured on the plant's true output
  // torque (adaptive, 6 shifts; nominal / x_max -10 %): 20 ms dip 44.4 / 43.8 N m, 30 ms
  // 44.8 / 44.9, 40 ms 45.8, 50 ms 47.1 / 49.3, 60 ms 51.5, 100 ms 52.2, and shift time and
  // clutch energy fall with it. Past ~50 ms a cliff: with a slow ramp the on-coming clutch
  // stalls part-way through Region 3 (~20 N m for 60 ms at 100 ms) while the converter's
  // turbine torque, raised by that clutch's drag early in the phase, relaxes again (46.9 ->
  // 43 N m), and the output torque at the hand-over is ~r2 T_t. Holding the off-going
  // clutch on to 50 ms loses the gain: it is the earlier release that pays.
  // The onset's refinement (onset_glr.hpp) wants ~50 ms of samples under the torque
  // phase's law after the contact, so a short phase alone cut them (campaign, 30 ms: t23
  // p95 12-15 ms, 215/225 converged, x_free -10 % 18/25); torque_law_min_s keeps the
  // on-coming clutch on the law (and the onset test its samples) past the release.
  // Full campaign, 50 ms / 30 + 50 ms (dip on the truth, last 10 adaptive shifts minus the
  // baseline's, each strategy with the same loops): dip worse than the baseline on 6 / 2 of
  // 9 plants, better on 3 / 6 (nominal +0.9 / -0.5 N m, absolute 47.2 / 44.8); shift time,
  // peak, flare and energy better on every plant either way; converged 225 / 223 of 225
  // (x_free -10 % 25 / 23, against the truth 24 / 24); t23 p95 6.6-10.7 / 8.1-11.6 ms.
  // 40 + 50 ms, the default since session 8 (full campaign): dip worse than the baseline on
  // 3 plants (K_is +10 % +0.9, x_free +10 % +2.3, x_max -10 % +0.7 N m), better on 5
  // (nominal -0.2 +- 0.2, absolute 45.5), equal on 2; converged 225/225 (against the truth
  // 225/225); t23 p95 8.3-11.8 ms; t34 p95 1.3-4.2 ms but x_free -10 % 8.6 (6.9 with 50 ms).
  // Why t34 reads late there: the off-going clutch, released at the inertia phase's start,
  // vents slowly (its ball check), and the faster ramp brings the piston to the plates
  // sooner after the release: the clutch still has ~18 N m of capacity at t34 and breaks
  // away 1-7 ms after it (1.7-3.2 ms with 50 ms; traced, calibrated controller, 16 shifts),
  // and the breakaway is what the detector sees. A lower ofg_margin (1.0) leaves less
  // capacity (the calibrated controller's t34 p95 4.0 -> 2.1 ms) but not on the campaign
  // (x_free -10 % 8.5 ms). 40 + 55 ms loses the dip's gain (nominal +0.9 N m), and 30 +
  // 50 ms costs x_free -10 %'s convergence (above).
  double torque_phase_s = 0.04;
  double torque_law_min_s = 0.05;  // the on-coming clutch on the torque phase's law at least this long
  // When the torque law's PI keeps its integral at zero until the contact is detected.
  // Before that its error is the ramp's target against a clutch that carries nothing (or
  // only its first N m, under the noise), and the integral it winds up meets the contact as
  // pressure the law never asked for; the feed-forward and the proportional part still act.
  // It matters where a fill ends by the clock before the contact. kAfterApproach: only in
  // the torque phases the approach pressure's clock began (the adaptive shaper's first fill
  // and overdue fills: the fill's end was a guess, not a sign of the contact); with it the
  // first fill time can leave the VFS's delay before the earliest contact (105 ms), and
  // the first shift's dip is within 0.7 N m of the baseline's median on all nine plants
  // (controller/README.md, session 13). kAlways: every torque phase, the calibrated
  // baseline's too, whose fill time ends before the contact off-nominal: the baseline then
  // gains most (full campaign: its energy 4-18 J lower on seven plants, its dip on x_free
  // -10 % 41.9 -> 38.8 N m, ~1 N m higher on K_is -10 % and x_max +10 %), the adaptive
  // controller's learned shifts not at all (session 12). Not the default because it
  // changes the reference the results are stated against.
  TorquePiWait torque_pi_waits_for_contact = TorquePiWait::kAfterApproach;
  double inertia_phase_s = 0.30;
  // The speed change's own time, from the off-going clutch's breakaway to ratio_2 (0:
  // inertia_phase_s). The speed cannot change before the off-going clutch lets go, at t34
  // where the turbine torque is above Region 3's ceiling, 50-80 ms into the phase, and the
  // ramp from the phase's start then asks for it to be done by the phase's end: in
  // 0.22-0.25 s, not 0.30. The feed-forward's deceleration torque J_t (r1 - r2) w_o / T is
  // that of the change as it is asked for when T is this; with 0.30 it is ~20 % short and
  // the PI makes up the rest after the breakaway. Why it matters beyond the loop: the harder
  // step at the plates tears the off-going clutch loose more sharply and the breakaway's
  // read of t34 is sharper. The default since session 20. Full campaign at 25 % pedal, 80
  // degC (/tmp/s20_p25sc against /tmp/s19_p25 at 0): converged 223 against 221 of 225
  // (x_free -10 % 25 against 23), against the truth 225 against 220; t34 p95 within 3.3 ms
  // on eight plants (K_is -10 % 4.7 -> 3.3, x_max -10 % 4.0 -> 3.3; x_free -10 % 7.9 -> 6.7,
  // its tie-up p95 5.8 -> 4.6); the dip up to 2.7 N m lower learned (nominal +0.1) and
  // 0.8-2.0 baseline, so the learned lead over the baseline 1.1-4.3 N m against 1.2-4.7
  // (nominal 1.9 against 3.0), energy worse on three plants against four (session 17's
  // first measure: /tmp/s17_one).
  // Other pedals: controller/README.md, "The speed change's own time".
  double speed_change_s = 0.25;
  // The reference re-aimed at the speed change (false: the phase's one ramp). Once the
  // off-going clutch's slip -(w_t - r1 w_o) reaches speed_change_slip_radps, the reference
  // goes from where it stands to ratio_2 at speed_change_s after the change began (the slip's
  // time at that rate, back from now). Before that the phase's ramp stands: its PI, winding
  // up against the held clutch, is what pushes an undriven piston to the plates (with the
  // reference held at ratio_1 until the change, t34 came ~25 ms later and the dips were
  // 62-68 N m against 48-52; traced). With the one ramp a shift's speed change took whatever
  // the ramp had left at the breakaway, so its length followed the fill: the plates came
  // later into the phase on a baseline shift (nominal, traced with campaign_run --trace: 68
  // ms in against a learned shift's 54) and its change was shorter and harder (277 against
  // 287 ms), which cost the learned shifts 35 J (~6 J per ms of the breakaway's lead) and
  // spared their peak. Re-aimed, the two changes run alike (test
  // TheReaimedSpeedChangeRunsLearnedAndBaselineShiftsAlike), and the comparison is of the
  // fills. The default since session 23: full campaign at 25 % (/tmp/s23/reaim against
  // /tmp/s23/n25), learned minus baseline on nominal (+- 2 SE): energy +2 +- 8 J against
  // +16 +- 9 (the "no worse on nominal"), peak +0.2 +- 0.7 N m against -4.8, dip
  // -2.0 against -2.2; energy -21..+21 J (worse on K_is +10 % +21, x_free +10 % +15) against
  // -17..+44 (worse on five); the peak better on four by 1.1-1.4 N m, equal on five, against
  // all nine by 2.9-6.3; converged 225 / 225 either way. Oils in turn (/tmp/s23/rcyc): the learned
  // energy in the same oil worse by 2 SE on no plant and oil (-24..+7 J at 80 degC, up to
  // 350 J less in hot oil), 225 / 222 (the one ramp's 225 / 224, session 22). 40 %: 225 /
  // 225 against 222 / 224.
  bool speed_change_reaim = true;
  double speed_change_slip_radps = 5.0;
  // The turbine torque in the speed change's feed-forward, once the change is under way
  // (beyond the thesis, session 28). kFrozen: the value frozen at the shift's start, and the
  // ratio PI makes up the rest. kConverter: once re-aimed with the model at the plates, the
  // reference is planned afresh from the measured ratio to 2nd at speed_change_plan_s from
  // the change's start (bumpless: the proportional push that jump drops goes into the
  // integral, which then leaks with ratio_integral_leak_s), and the feed-forward carries the
  // converter's turbine torque along that plan (the header's equations), the engine's speed
  // predicted from its low-passed measurement (engine_speed_tau_s) then. Session 29: the
  // plan's time counts from the re-aim (speed_change_plan_from_reaim); the figures below are
  // session 28's, from the backdated start over 0.29 s. Only on shifts whose
  // frozen turbine torque is near or above Region 3's ceiling (speed_change_plan_margin_nm;
  // decided at the re-aim: well below it, at
  // 15 % pedal, the turbine lurches at the plates and a plan started mid-lurch raised the
  // calibrated shifts' peak 157 -> 198 N m on x_max -10 %; those shifts run as kFrozen, bit
  // for bit), and not on a shift run on to the plates (torque_phase_to_plates_nm), which has
  // its own push.
  // Why: over a change the turbine torque rises from ~47 to ~104 N m (nominal, 25 %: the
  // engine, pulled down with the turbine, gives up its inertia torque through the pump).
  // With the frozen value the PI carried up to 128 kPa of the command and the ratio lagged
  // its reference by ~0.23 rms (~28 ms) through the change, and by how much depended on
  // where in the phase the breakaway fell: a learned shift, breaking away earlier, ran a
  // longer change than the baseline's, and on K_is +10 % dissipated 25 J more (campaign).
  // With the plan's turbine torque the ratio is off its reference by 0.05 rms, learned and
  // baseline alike (test TheConvertersTurbineTorqueRunsTheSpeedChangeOnItsPlan). Full
  // campaign at 25 % (/tmp/s28/CV3 against /tmp/s27/C25): the peak 9-13 N m lower in both
  // strategies on every plant (nominal learned 131.0 -> 119.3, baseline 132.1 -> 120.5) but
  // the baseline's on x_max -10 % (132.6 -> 132.9), the learned energy 21-43 J lower, the
  // learned shifts 4-8 ms shorter, dips within 0.7 N m; 222 / 225 converged (three runs
  // at 24 / 25, two of them on t23's noise), all against the truth; the learned energy
  // now better than the baseline's by 2 SE on eight plants and equal on K_is +10 % (+25 ->
  // -6 +- 7 J; x_free +10 % +17 -> -12 +- 9), x_free -10 %'s t34 p95 5.3 -> 4.6 ms.
  // Why the plan and not the measured speeds: the maps are steep near coupling (~3 N m of
  // T_t per rad/s of engine speed), and the turbine torque of the measured speeds closes a
  // loop through the converter (more clutch torque slows the turbine, which raises T_t) and
  // through the shaft's oscillation in the output speed: traced, the ratio swung 2.8-3.8.
  // Why from the measured ratio: from where the reference stood (ahead of the turbine by
  // ~0.2-0.3) the plan's torque came on top of the PI's push and the change ran 10-20 rad/s
  // ahead, the peak 30-50 N m higher. Why at the plates: at 15 % pedal the slip creeps past
  // speed_change_slip before them (shift_controller.cpp). The push before the change still
  // asks for a change of speed_change_s: a longer one there made the plates 2-5 ms later
  // and the baseline's dip 1-2 N m deeper.
  SpeedChangeFf speed_change_ff = SpeedChangeFf::kConverter;
  // kConverter: the plan's length (0: speed_change_s), from the re-aim (0.29 s from the
  // backdated start below, session 28: either gives a learned change of ~273 ms).
  double speed_change_plan_s = 0.275;
  // kConverter: the plan's time counts from the re-aim's tick (the first with the off-going
  // slip seen past speed_change_slip), not from the change's start backdated at the plan's
  // rate (false, session 28). Why: the off-going clutch let go at the plates steps its slip
  // ~9 rad/s within ~8 ms, much faster than the plan's ~310 rad/s^2, so the backdate put the
  // start 16-42 ms before the breakaway (nominal, seed 1: 23 ms on average), by as much as
  // the slip seen on the re-aim's tick (7.2 +- 1.4 rad/s) and the step's hardness. The
  // change's length then followed the step at the plates: region3_drive at 120 kPa against
  // 100 ran learned changes 3.6-4.8 ms shorter and peaks 2.2-3.1 N m higher (full campaigns
  // /tmp/s28/M120c against /tmp/s28/CV3), and a change's length scattered from shift to
  // shift (sd over a run's last 10 shifts and runs 3.2-6.0 ms). From the re-aim: 0.7-2.9
  // ms and 1.0-1.5 N m (/tmp/s29/A120 against /tmp/s29/A100, both 0.27 s), sd 1.0-3.5 ms
  // on eight plants (K_is -10 % 5.8). What is left follows the re-aim's own tick, which a
  // harder step brings sooner (test TheSpeedChangesPlanCountedFromTheReaimKeepsItsLength:
  // 1.9 ms shorter at 120 kPa, backdated 2.8). The default since session 29,
  // with region3_drive 120 kPa (which it made possible; controller/README.md, Measured).
  bool speed_change_plan_from_reaim = true;
  double ratio_integral_leak_s = 0.030;  // kConverter: the integral's leak after the re-aim (0: none)
  double engine_speed_tau_s = 0.010;     // the engine speed's low-pass (10 ms frames, ~3 rad/s noise)
  // kConverter only where the frozen turbine torque is above Region 3's ceiling less this
  // (the calibrated ceiling at full slip is ~40.5 N m; 25 % pedal shifts carry 42-47, within
  // its noise of it, 15 % ones ~21). With no margin a share of the 25 % shifts fell to the
  // frozen torque: the full campaign's peak spread doubled, and K_is +10 %'s learned energy
  // went back to the baseline's (+3 +- 8 J, /tmp/s28/CV4).
  double speed_change_plan_margin_nm = 10.0;
  double kp_torque_papnm = 600, ki_torque_papnms = 15000;
  double kp_ratio_pa = 150e3, ki_ratio_pas = 1.5e6;
  double ofg_margin = 1.15;        // OFG capacity over the torque it must still carry
  double ofg_floor_nm = 5;
  // The torque phase run on to the plates where the turbine torque is well above what the
  // on-coming clutch can carry in Region 3 (beyond the thesis, whose 25 % pedal shifts carry
  // ~46 N m against a ceiling of ~40): where the frozen turbine torque exceeds the ceiling
  // by more than this (N m; 0: never), the phase does not end on its clock but once the
  // on-coming clutch is seen past the ceiling (by the breakaway's margin) or carrying 95 %
  // of the turbine torque, the off-going clutch carrying the rest on the phase's law until
  // then. Why: at 40 % pedal (~84 N m against ~40) the phase's 40 ms ramp ends with the
  // piston still in Region 3, the off-going clutch was released on the clock and the engine
  // flared for the ~35 ms to the plates (27 rad/s, traced; the baseline 24). Such a shift's
  // t34 is the crossing itself (the off-going clutch, held to the plates, lets go only when
  // the inertia phase's push overcomes its vent's residual, ~30 ms later), read at the
  // phase's end on the torque phase's samples (DetectorParams::torque_phase_lag_s), and its
  // inertia phase's feed-forward takes the converter's turbine torque as it is then (low-
  // passed over live_turbine_torque_tau_s): it has risen from the frozen value by 15-25 N m
  // as the engine answered the load, and the frozen value left the push too weak to break
  // the off-going clutch loose. That push also carries ofg_overpower times the off-going
  // clutch's capacity as commanded at the hand-over, venting with ofg_vent_tau_s: held to
  // the plates, the clutch still has ~55 N m there at 40 % pedal and vents to its slow
  // stage's ~25 in ~15 ms, and without it the two clutches held each other ~35 ms (the
  // dip 117 N m, the peak 157). 2 was the calibration (traced, five plants x 3 runs at 30,
  // 35, 40 and 60 % pedal: 1 left a 22-27 ms tie-up, 3 overshot at 60 %, peak 334 N m);
  // since session 31 the push is that capacity plus ofg_overpower_margin_nm instead.
  // Below the threshold the off-going clutch's slow vent covers the excess and the phase
  // ends on its clock: at 30 % pedal (~13 N m over) the flare is 8 rad/s and the dip 52 N m
  // with it released on the clock, against 4 and 77 run on to the plates. So the
  // threshold: 25 % pedal shifts (~3 N m over) and 30 % ones stay as they were.
  double torque_phase_to_plates_nm = 15;
  double live_turbine_torque_tau_s = 0.020;
  double ofg_overpower = 2.0;
  // > 0: that push is the off-going clutch's capacity at the hand-over plus this (N m),
  // venting with it, instead of ofg_overpower times the capacity (session 31; 0: the
  // factor). Why: the capacity grows with the turbine torque's excess over the ceiling, so
  // one factor was too weak at 35-40 % pedal and too strong at 60 %. Nominal, two seeds,
  // dip / peak / energy of the calibrated shifts, twice the capacity against it plus 70 N m:
  // 35 % 69.2 / 148.8 / 2439 -> 66.4 / 120.9 / 2415, 40 % 70.3 / 112.6 / 2754 -> 69.9 /
  // 96.6 / 2730, 50 % 76.9 / 95.1 / 3400 -> 75.9 / 78.2 / 3417, 60 % 94.5 / 172.9 / 4061 ->
  // 97.6 / 105.0 / 4170 (50 / 90 N m: the 50 % peak 67 / 108, the 60 % one 73 / 136).
  // Full campaign at 40 % (/tmp/s31/P40m against /tmp/s31/P40): the peak 14-18 N m lower
  // on every plant in both strategies, the energy 20-30 J lower, the learned dip 1.5-5.1 N m
  // lower (its lead over the baseline's better by 2 SE on five plants); 219 / 222 converged
  // against 220 / 224 (by the detected times / the truth). At 60 % (/tmp/s31/P60m against
  // /tmp/s31/P60): the peak 160-185 -> 91-113 N m on every plant in both strategies, for
  // ~100 J (2.5 %) more energy and a dip up to 1.5 N m deeper learned, 1.4-4.2 baseline (the
  // learned lead better by 2 SE on six plants); 217 / 220 against 212 / 223.
  double ofg_overpower_margin_nm = 70.0;
  // The adaptive controller's hand-over in a torque phase run on to the plates (beyond the
  // thesis; session 32): where the model's t34 is trusted in this oil (the Region-3 drive's
  // trust, Theta1::region3_drive_cells), the phase ends to_plates_model_lead_s before the
  // model's t34 instead of when the observer sees the on-coming torque past the ceiling.
  // Why: that crossing is seen ~10 ms after the plates (the observer's lag), and until then
  // the off-going clutch is still commanded to hold what the on-coming one cannot; at the
  // plates the on-coming torque steps 40 -> ~105 N m against it, the two hold each other
  // until the push breaks it loose (tie-up ~16 ms at 35 % pedal), and the output shaft falls
  // all that while: the dip grows ~2.5 N m per ms of it (nominal, 35 %, traced). The lead is
  // the VFS delay (ClutchModelParams::delay_s), so the release and the push reach the valves
  // at the plates: 8 ms read t34 15 ms off (p95), 12 ms let the off-going clutch slip before
  // the plates on a third of the shifts. The crossing, still the shift's t34 evidence, is read
  // as the torque phase would have, on the driveline observer's estimate while 1st gear holds
  // (on the inertia phase's formula, which takes the off-going clutch as venting from the
  // hand-over, it read 4-10 ms early and the model followed it). The baseline has no model
  // and hands over as before; shifts not run on to the plates (25-30 % pedal) are untouched.
  // Full campaigns (session 32), learned minus baseline: the dip better on all nine plants by
  // 11.5-18.4 N m at 35 % (worse on six by 1.2-4.5 before), 15.1-22.3 at 40 % and 30.8-37.0
  // at 60 %; the energy 99-190 / 125-224 / 255-347 J lower; the plants' tie-up p50 11-20 ->
  // 3-14 ms.
  // Converged (by the detected times / against the truth) 222 / 212 at 35 % (218 / 203
  // before), 220 / 225 at 40 %, 216 / 219 at 60 %. The cost: where the crossing reads t34
  // early (K_is +10 % and x_free +10 %, whose true ceilings are above the calibrated one,
  // 5.5-6.6 ms early at 35 %) the model follows it and the hand-over comes before the plates:
  // the off-going clutch slips forward first on 13-16 % of those plants' shifts at 35 %, 4 and
  // 24 % at 40 % (none at 60 %), still with the dip 12-16 N m better than the baseline's.
  bool to_plates_on_model_t34 = true;
  double to_plates_model_lead_s = 0.005;
  double to_plates_read_fall_nm = 10.0;  // the crossing read on the rise once the estimate falls this far
  // The off-going clutch's drag after the hand-over (beyond the thesis; session 25). Released
  // at the hand-over, the off-going clutch's chamber falls within ~10 ms to where its piston
  // starts back through the plates' compliance, and from there it drains slowly: its
  // capacity falls near linearly, ofg_drain_nm extrapolated to the hand-over, to none
  // ofg_drain_s later (traced at 25 % pedal, nominal and x_free -10 %, every shift alike
  // whatever the torque phase left: 25.9, 19.8, 11.5, 7.4 N m at 20, 50, 100, 120 ms; the
  // off-going clutch is the same on every plant). The drain's time follows the oil's
  // viscosity to ofg_drain_visc_exponent (fitted at 95 and 110 degC: 137 ms and ~120).
  // At the plates (~50 ms in at 25 %) it still has ~20 N m, so the on-coming clutch's step
  // there first breaks it loose and then, for ~100 ms, carries it slipping against the
  // turbine's deceleration, which the ratio loop otherwise makes up late. ofg_drag_ff times
  // that capacity is added to the inertia phase's feed-forward once the off-going clutch is
  // seen slipping (its slip from the speed frames past speed_change_slip), the model is at
  // the plates and t34 is settled (read, no breakaway still watched for), in shifts not run
  // on to the plates (those carry ofg_overpower instead). 0: off (as before session 25).
  // The default since session 25: full campaign at 25 % (/tmp/s25/D3 against /tmp/s24/C) the
  // peak 5-9 N m lower on every plant in both strategies (nominal learned 138.6 -> 130.6,
  // baseline 138.2 -> 132.1), energy and dip within the noise; the learned peak now better
  // than the baseline's by 2 SE on eight plants (-0.8..-3.0 N m; K +10 % -0.7 +- 1.2),
  // against four of nine.
  // Gain 1 is the physics: the drag is what the on-coming clutch must carry on top of the
  // turbine's deceleration.
  double ofg_drag_ff = 1.0;
  double ofg_drain_nm = 29.6;
  double ofg_drain_s = 0.160;
  double ofg_drain_visc_exponent = 0.42;
  // Region-3 drive (adaptive strategy, beyond the thesis): from the declared contact until
  // the model's t34 (or the detected one), the on-coming command is at least the Region-4
  // pressure of Region 3's ceiling torque (the chamber's pressure with the piston at the
  // plates, ~190 kPa here) plus a margin, on shifts after one whose modelled t34 was
  // within region3_drive_trust_s of the detected one (Theta1::region3_drive), and not after
  // an over-boost (the boost still on region3_drive_over_boost_s past the declared contact:
  // the piston is at the plates already). Why: the shaft's minimum comes at t34, with the
  // on-coming clutch at Region 3's ceiling (~40 N m) and the locked off-going clutch
  // carrying the rest, and it is deeper the longer the crawl from t23 to t34 lets the
  // converter's turbine torque relax; the torque law's PI, winding up against a torque
  // Region 3 cannot give, drove the crawl until now. The model's end keeps the push off a
  // piston already at the plates (a floor held to a late-detected t34 drove the on-coming
  // clutch to 94 N m against the off-going one: first shifts dipped 95-113 N m), and the
  // trust keeps it off models that do not know where the plates are.
  // The margin is learned per plant (Theta1::region3_drive_margin_pa, learn_region3_drive):
  // it starts at region3_drive_pa and is also bounded by it; a driven shift whose model t34
  // came more than the trust after the detected one (the piston driven to the plates before
  // the model said) lowers it by region3_drive_step_down_pa, one that held raises it by
  // region3_drive_step_up_pa, and one whose t34 was read after the model's leaves it (a
  // tie-up reads t34 late; learn_region3_drive says why, session 24). Why learned: 100 kPa cut the
  // learned dip by 3-7 N m on every plant, but on x_free -10 % (whose Region-3 length the
  // model does not adapt: it fits the undriven crawl through K1, K2) the model puts a
  // hard-driven crawl's t34 ~10 ms late, and driven and undriven shifts then disagree
  // (campaign convergence there 19-20/25); 70 kPa keeps it (controller/README.md). The model's
  // own miss is the evidence of how hard this plant's piston may be driven by it; the slow
  // rise against the fast fall keeps misses rare once it has settled. 0: off.
  // 120 kPa since session 29 (100 before): with the speed change's plan counted from the
  // re-aim (speed_change_plan_from_reaim) the harder drive no longer shortens the change,
  // and it reads t34 within 4 ms (p95) on all nine plants at 25 % pedal, cuts the dip by
  // ~2 N m and the energy by ~20 J more, at a learned peak equal to the baseline's
  // (controller/README.md, Measured, "Session 29"). At 100 kPa x_free -10 %'s t34 p95 was
  // 4.6 ms; with the plan from the backdated start 120 kPa cost the peak 2.2-3.1 N m.
  double region3_drive_pa = 120e3;
  // The bound on shifts whose turbine torque is below Region 3's ceiling less
  // speed_change_plan_margin_nm (15 % pedal): there the on-coming clutch takes the torque in
  // Region 3 and the off-going one creeps loose before the plates, so the step at the plates
  // reaches the shaft. At 120 kPa there (full campaign at 15 %, /tmp/s29/N15 against
  // /tmp/s27/P15new at 100) the learned peak was worse than the baseline's on five plants by
  // 2.3-4.0 N m (four by 1.6-2.4 at 100 kPa), for a dip 1.4-2.4 N m better. It bounds what
  // is applied, not what the oil's cell learns. 0: no drive there.
  double region3_drive_below_ceiling_pa = 100e3;
  // Below Region 3's ceiling less this (N m) for that bound, the turbine torque frozen at the
  // shift's start. The same 10 N m as the plan's own test (speed_change_plan_margin_nm) by
  // default, but its own knob: 20 % pedal shifts (~30-34 N m against the threshold's 30.5,
  // the ceiling's ~40.5 less 10) straddle it, and a calibrator may want the plan and the
  // drive's bound to part there (until session 31 the plan's margin decided both).
  double region3_drive_below_ceiling_margin_nm = 10.0;
  double region3_drive_step_down_pa = 15e3;
  double region3_drive_step_up_pa = 1e3;
  double region3_drive_trust_s = 0.005;
  // A driven shift whose plates came early lowers the margin only when the cell's driven
  // shifts before it in that oil did too, this many in a row (Region3DriveCell::early_misses;
  // 1: every one, as before session 26). Why: at 25 % pedal the early misses are mostly the
  // breakaway's read, not the piston. In session 25's campaign (225 runs, 30 shifts) 145
  // driven shifts stepped down, and in 114 of them the model's t34 was within the trust of
  // the plant's true one: the read had come early (all 75 from the tenth shift on; x_free
  // -10 % 34 of 38). And a step down costs 15 shifts of step-ups to undo, so each read
  // early by the slip's noise left the drive lower and the next tie-up longer (x_free -10 %:
  // reads early by 6-13 ms took the margin from 94 to 79 kPa). What the piston's own early
  // plates give is systematic and repeats shift after shift. Full campaign at 25 % (/tmp/s26/C2 against
  // /tmp/s25/D3): x_free -10 %'s t34 p95 7.3 -> 5.2 ms, its tie-up p95 4.6 -> 2.1 (from the
  // tenth shift: 4.5 -> 1.2, its margin's median 92 -> 100 kPa), its learned dip -1.5 ->
  // -3.2 N m against the baseline's; the other plants within the campaign's noise; 225 / 225
  // converged, all against the truth. With the oil at 80 / 95 / 110 degC in turn the same at
  // 80 and 95 degC (x_free -10 % tie-up p95 4.1 -> 1.2 ms at 80) and nothing at 110, where
  // the drive's wait keeps it off (region3_drive_after_release_s); 30 % pedal 161 / 216
  // converged against 164 / 213.
  int region3_drive_confirm = 2;
  // The trust and the margin are kept per oil (Theta1::region3_drive_cells, a TCU's
  // adaptive table): a shift is driven by the trust of the last shift in oil within
  // region3_drive_oil_band_c of its own, and teaches the cell within region3_drive_cell_c of
  // its oil (a new one where none is). The trust says where the model put the plates in that
  // oil. Why the band: with the oil at 80 / 95 / 110 degC in turn, a model whose t34 held at
  // 80 drove the next shift's piston at 95 to the plates ~8 ms before the model said so,
  // against the off-going clutch (breakaway 4-12 ms after t34, t34 read that late, dips
  // 50-58 N m; campaign t34 p95 up to 20 ms). Why the cells: with one cell following the
  // last shift's oil (region3_drive_cell_c 200: as before session 15) the band then left the
  // drive off on every shift, and the learned dip at 80 degC deeper than the baseline's on
  // eight plants; with a cell per oil it is shallower on all nine, at a cost in energy and in
  // the t34 read under the drive in hot oil (controller/README.md, session 15). At one oil, or
  // with the oil moving by less than the cell from shift to shift, one cell follows it and
  // either width is the same; band 200: any oil's nearest cell.
  double region3_drive_oil_band_c = 5.0;
  double region3_drive_cell_c = 5.0;
  double region3_drive_over_boost_s = 0.010;
  // The drive's floor waits until the model, driven by it from then on, would put the
  // piston at the plates no sooner than this after the off-going clutch's release (its
  // command's zero at the inertia phase's start; model_t34_forecast_s). Why: a released
  // clutch keeps 20-27 N m of capacity for tens of ms (its piston drains back through its
  // own isolation spring's travel at the orifice's pace: 27 -> 0 N m over ~100 ms), so a
  // piston driven to the plates sooner meets it still holding and the two are tied up until
  // the on-coming torque tears it loose. Traced (x_max -10 %, oil 80 / 95 / 110 degC in
  // turn, the drive on from the declared contact): hot driven pistons reached the plates
  // 18-34 ms after the release (38-44 at 80 degC), the off-going clutch broke away 10-22 ms
  // after the true t34 (1-3 at 80), t34 was read at that breakaway, the miss lowered the
  // margin and the smaller step at the plates lengthened the next tie-up (dips 61-69 N m).
  // The model's flow follows the oil, so the wait does too. Campaigns at 80 / 95 / 110 degC
  // in turn (9 plants x 25 starts; controller/README.md, session 16), 0 / 40 / 50 ms:
  // converged 204 / 205 / 212 of 225 (against the truth 176 / 173 / 187), t34 p95 3.4-17.1 /
  // 3.1-13.3 / 2.1-11.7 ms, driven shifts' t34 read p95 at 110 degC 17.6 / 10.6 / 5.0 ms;
  // the learned dip against the baseline at 110 degC 14-30 / 14-40 / 14-36 N m shallower
  // (40 ms: what 80 degC gave by itself). At 80 degC alone 50 ms changes 56 of 252 runs and
  // no figure beyond its noise. 0: the floor from the declared contact.
  double region3_drive_after_release_s = 0.050;
  // The wait holds the floor off only while it delays the plates: once the model, on the
  // command the shift has now (the torque law's or the ratio loop's, rising as their PIs
  // wind up against Region 3), would put the piston at the plates before the earliest time
  // too, the floor comes on. Why: in hot oil the piston gets there that soon undriven, and
  // the wait then only made the step at the plates smaller. Traced (x_free -10 %, oils 80 /
  // 95 / 110 degC in turn, a calibrated start): at 110 degC the drive was off on every
  // shift, the plates came 40-44 ms after the release on a command of 268-277 kPa and the
  // off-going clutch held 5-7 ms (t34 read that late, the cell's trust withdrawn, dips
  // 44-47 N m); with the floor on them, 37-46 ms, ~1 ms, 33-36 N m. Campaign with the oils
  // in turn (/tmp/s26/C3cyc against /tmp/s26/C2cyc): x_free -10 % converged 25 / 25
  // against the truth (22), its t34 p95 10.2 -> 8.7 ms, tie-up p95 8.0 -> 6.4 (at 110
  // degC its median 6.6 -> 1.1, driven 1 % -> 77 % of its shifts), its dip against the
  // baseline -6.4 -> -10.7 N m; K_is -10 %'s t34 p95 5.4 -> 4.3, tie-up 3.2 -> 1.3; the
  // rest within noise.
  // At 80 degC alone (/tmp/s26/C3 against /tmp/s26/C2) 3 of 252 runs change, all on x_free
  // -10 %, and no figure beyond its noise.
  // false: the wait on the driven forecast alone (as before session 26).
  bool region3_drive_wait_checks_undriven = true;
  double lock_slip_radps = 2.0;
  double lock_pa = 1.2e6;
  double lock_ramp_paps = 6e6;
};

struct Pi {
  double integral = 0;
  double step(double error, double dt, double kp, double ki, double lo, double hi);
};

// The off-going clutch's capacity on its slow drain this long after its release
// (ClosedLoopParams::ofg_drain_*), N m: ofg_drain_nm (1 - t / T), T = ofg_drain_s
// visc_ratio^ofg_drain_visc_exponent, visc_ratio = mu(T_oil) / mu(T_ref) (oil_viscosity_ratio).
double ofg_drain_capacity_nm(const ClosedLoopParams& p, double t_since_release_s, double visc_ratio);

}  // namespace clutch_hil::controller
