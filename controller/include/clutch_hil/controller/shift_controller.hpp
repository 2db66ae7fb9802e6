// The shift scheduler and sequencer: decides the 1->2 upshift from vehicle speed and
// pedal, runs its phases (boost, stroke, torque phase, inertia phase, lock-up) with the
// estimator, the shaper, the closed loops and the torque feedback, and aborts to a safe
// state (shift abandoned, 1st held: off-going clutch applied, on-coming released) on
// stale, missing or corrupt input, saying why. One step per control tick, a pure function
// of the explicit state, the inputs and time; the per-shift summary it produces feeds the
// adapter (adapter.hpp) and the learned-state store.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "clutch_hil/controller/adapter.hpp"
#include "clutch_hil/controller/closed_loop.hpp"
#include "clutch_hil/controller/driveline_observer.hpp"
#include "clutch_hil/controller/estimator.hpp"
#include "clutch_hil/controller/f0_identification.hpp"
#include "clutch_hil/controller/onset_glr.hpp"
#include "clutch_hil/controller/feedback.hpp"
#include "clutch_hil/controller/shaper.hpp"

namespace clutch_hil::controller {

enum class Phase : int { kIdle = 0, kBoost = 1, kStroke = 2, kTorque = 3, kInertia = 4, kLockUp = 5, kAborted = 6, kSettle = 7 };
const char* to_string(Phase p);

// Fault bits (TCU_Status.FaultFlags).
namespace fault {
constexpr uint16_t kSpeedsStale = 1 << 0;
constexpr uint16_t kObserverStale = 1 << 1;
constexpr uint16_t kEngineStale = 1 << 2;
constexpr uint16_t kStatusStale = 1 << 3;
constexpr uint16_t kObserverInvalid = 1 << 4;
constexpr uint16_t kCorruptFrames = 1 << 5;
constexpr uint16_t kStoreRefused = 1 << 6;
constexpr uint16_t kShiftTimeout = 1 << 7;
constexpr uint16_t kStoreWriteFailed = 1 << 8;  // a save of the learned state failed (store.hpp)
}  // namespace fault

struct ControllerInputs {
  double t_s = 0;                       // controller time (the plant time in lockstep)
  bool speeds_fresh = false, observer_fresh = false, engine_fresh = false, status_fresh = false;
  double turbine_radps = 0, output_radps = 0, engine_radps = 0, wheel_radps = 0;
  double engine_torque_nm = 0, pedal = 0;
  double observer_torque_nm = 0;
  bool observer_valid = false;
  int gear_engaged = 1;
  bool sequence_reset = false;
  double oil_temp_c = 80;
  uint64_t corrupt_frames = 0;          // cumulative rejections of the receivers
};

struct ControllerParams {
  ClutchModelParams model;              // theta0 lives in model.k1_fill, k2_fill, f0_n
  ShaperParams shaper;
  ClosedLoopParams loops;
  DetectorParams detector;
  DrivelineCalibration driveline;
  // Clutch torque through the fill and torque phase from the driveline observer (true) or
  // from the quasi-static balance of feedback.hpp with frozen inertia and converter terms.
  bool use_driveline_observer = true;
  DrivelineObserverParams observer;
  OnsetGlrParams onset;                 // t23 by the onset test (with the driveline observer)
  BreakawayParams breakaway;            // t34 by the off-going clutch's breakaway
  bool t34_from_breakaway = true;
  ClutchTorqueMap onc_map;
  ClutchTorqueMap ofg_map{0.12, 0.075, 0.009, 1000, 6};
  double line_pa = 1.6e6;
  double wheel_radius_m = 0.33;
  double shift_speed_base_mps = 4.8;    // schedule: upshift above base + slope * pedal
  double shift_speed_per_pedal_mps = 4.0;
  double max_shift_s = 1.5;             // a shift not locked by then is abandoned
  uint64_t corrupt_burst = 5;           // this many new corrupt frames in one tick: abort
  double dt_s = 0.002;
  double tare_window_s = 0.030;         // no detection in the first ms of the fill
  double turbine_torque_tau_s = 0.200;  // low-pass of the converter-map turbine torque (idle)
  double ofg_release_s = 0.010;         // t34: samples ignored right after the hand-over
  double ofg_vent_tau_s = 0.040;        // off-going clutch venting (torque decay), calibrated
  F0IdentificationParams f0_ident;
};

struct ShiftSummary {
  int index = 0;
  bool aborted = false;
  std::string abort_reason;
  double start_s = 0;
  double oil_temp_c = 80;               // at the start
  double t23_hat_s = -1, t34_hat_s = -1, t23_s = -1, t34_s = -1;  // model and detected, from start
  double t23_declared_s = -1;           // t23 as declared in the loop (t23_s: refined after it)
  double boost_time_s = 0, stroke_pressure_pa = 0, converged_p_s_pa = -1;
  bool fill_overdue = false;            // the stroke stage outwaited stroke_max_s (shaper.hpp)
  double shift_time_s = -1, fill_delay_s = -1;
  double torque_dip_nm = 0, torque_peak_nm = 0, turbine_flare_radps = 0, clutch_energy_j = 0;
  // The Region-3 drive's floor was on in this shift (closed_loop.hpp), at this margin.
  bool region3_driven = false;
  double region3_drive_margin_pa = 0;
  // The torque phase ran on to the plates (ClosedLoopParams::torque_phase_to_plates_nm).
  bool torque_phase_to_plates = false;
  // ... and was handed over on the model's t34 (ClosedLoopParams::to_plates_on_model_t34).
  bool handed_over_on_model = false;
  // F0 from this shift's inertia phase (f0_identification.hpp); not ok when it could not be
  // had (aborted, no t34 detected, too short a window).
  F0Fit f0_fit;
  // The shift's ONC command history at dt (the adapter re-runs the model on it).
  std::vector<double> onc_cmd_pa;
};

struct ControllerState {
  Phase phase = Phase::kIdle;
  double phase_start_s = 0;
  EstimatorState est;
  ShaperState shaper;
  DetectorState detector;
  DrivelineObserverState driveline;     // runs while 1st gear holds (idle, fill, torque phase)
  DrivelineObserverState zero_torque;   // the same with the clutch's torque held at zero (fill)
  OnsetGlrState onset;                  // t23 from zero_torque's innovations
  BreakawayState breakaway;             // t34 from the off-going clutch's slip
  InertiaPhaseSamples inertia;          // for F0 (f0_identification.hpp)
  bool breakaway_decides_t34 = false;   // this shift: the turbine torque is above the ceiling
  bool region3_drive_started = false;   // this shift: the Region-3 drive's floor applied (latched)
  bool t34_crossing_pending = false;    // this shift: ended on the model's t34, the crossing still to read
  double pending_peak_nm = 0;           // ... the on-coming torque estimate's highest since, N m
  Pi torque_pi, ratio_pi;
  Theta1 theta1;
  std::vector<double> p_s_samples;
  std::vector<double> contact_samples_s;  // detected t23 of recent shifts, s from the fill start, referred to the reference oil (boost cap)
  double onc_cmd_pa = 0, ofg_cmd_pa = 0;
  double prev_turbine = 0, prev_output = 0;
  double a_t = 0, a_o = 0;              // filtered accelerations, rad/s^2
  double a_t_slow = 0, a_o_slow = 0;    // low-passed while idle, rad/s^2
  double a_t_ref = 0, a_o_ref = 0;      // frozen at the start of the shift, rad/s^2
  double stroke_floor_pa = 0;           // last command of the stroke stage
  double ofg_at_handover_nm = 0;        // off-going torque when the inertia phase began
  double onc_torque_est_nm = 0;          // tared: zero while the clutch has no capacity
  double onc_torque_raw_nm = 0;          // before the tare, on the torque-phase scale
  int tare_n = 0;                        // offset of the torque estimate (engine-torque bias,
  double tare_nm = 0;                    // converter maps, observer): mean before t23, then
                                         // the detector's hinge offset
  double turbine_torque_est_nm = 0;      // low-passed map value (tracks while idle)
  double turbine_torque_ref_nm = 0;      // frozen at the start of the shift
  double turbine_torque_live_nm = 0;     // low-passed map value through the shift (live_turbine_torque_tau_s)
  double pre_shift_torque_nm = 0;
  double t_inertia_start_s = -1;
  double t_speed_change_s = -1;         // the speed change's start (ClosedLoopParams::speed_change_reaim)
  bool ofg_slipping = false;            // the off-going clutch seen slipping (ClosedLoopParams::ofg_drag_ff)
  double t_ratio_reaim_s = -1, ratio_ref_at_reaim = 0;  // when the reference was re-aimed, and its value then
  double ratio_ref = 0;                 // the speed-ratio loop's reference this tick (turbine / output)
  double engine_lp_radps = 0;           // the engine's speed low-passed (ClosedLoopParams::engine_speed_tau_s)
  bool converter_shift = false;         // this shift's change runs on the converter's plan (decided at the re-aim)
  double t_plan_s = -1;                 // when the change's plan took over (SpeedChangeFf::kConverter; -1: not yet)
  double ratio_at_plan = 0;             // the measured speed ratio then
  double engine_plan_radps = 0;         // the engine's speed predicted along the plan
  double w_o_at_plan = 0;               // the output speed then, rad/s
  double t_torque_start_s = -1;
  double w_o_at_inertia = 0;
  double lockup_cmd_pa = 0;
  uint16_t faults = 0;
  uint64_t corrupt_seen = 0;
  bool armed = true;                    // a shift may start (after a reset)
  bool time_seen = false;               // last_t_s holds the newest input time
  double last_t_s = 0;
  int shift_index = 0;
  ShiftSummary current;
  bool summary_ready = false;           // a shift ended this tick: `current` holds it
};

struct ControllerOutputs {
  double onc_pa = 0, ofg_pa = 0;
  Phase phase = Phase::kIdle;
  int region = 0;
  uint16_t faults = 0;
  int current_gear = 1, target_gear = 1;
};

ControllerState initial_controller_state(const ControllerParams& p, double t_s);
ControllerOutputs controller_step(ControllerState& s, const ControllerInputs& in, const ControllerParams& p);

// The Region-3 drive's adaptive table over the oil (Theta1::region3_drive_cells): the cell
// that answers for a shift in oil at oil_temp_c, the one nearest within
// region3_drive_oil_band_c (nullptr: none; nothing learned in this oil yet).
const Region3DriveCell* region3_drive_cell(const Theta1& th, double oil_temp_c, const ClosedLoopParams& p);
// The Region-3 drive's margin for a shift in this oil (Pa): its cell's learned one within
// the configured bound (closed_loop.hpp, region3_drive_pa), the bound where none.
double region3_drive_margin_pa(const Theta1& th, double oil_temp_c, const ClosedLoopParams& p);
// Whether a shift in this oil may be driven: its cell's last shift's model t34 held.
bool region3_drive_trusted(const Theta1& th, double oil_temp_c, const ClosedLoopParams& p);
// After a shift: its oil's cell (the nearest within region3_drive_cell_c; a new one where
// none is, its margin the nearest oil's) learns whether the next shift in that oil may drive Region 3 (the
// model's t34 held) and, if this one was driven, its margin stepped down on a miss or up on
// a hold (closed_loop.hpp). The cell moves to this oil; cells it now overlaps are dropped,
// and beyond kRegion3DriveCells the least recently taught.
Theta1 learn_region3_drive(const Theta1& th, const ShiftSummary& m, const ClosedLoopParams& p);

// What the adapter learns from one completed shift: e = model minus detected times (3.7)-(3.8),
// the command history, and F0 from the inertia phase.
ShiftEvidence shift_evidence(const ShiftSummary& m, double dt_s);

}  // namespace clutch_hil::controller
