// In-process closed loop: the real plant simulator and the real controller linked over the
// in-memory bus, in lockstep, through the real codec, E2E and receiver layers, in one
// thread (no hand-offs), so thousands of shifts fit in a test suite. The bus clock is
// the plant time, so a run is deterministic for a seed. This is the only code that links
// plant and controller; the controller binary never does.
#pragma once
#include <functional>
#include <vector>

#include "clutch_hil/controller/adapter.hpp"
#include "clutch_hil/controller/shift_controller.hpp"
#include "clutch_hil/plant/sim.hpp"
#include "clutch_hil/protocol/receiver.hpp"

namespace clutch_hil::harness {

// What the shift did to the driveline, from the plant's truth over the controller's shift
// phases (boost to lock-up). The summary's dip, peak and energy are the controller's own,
// from the torque observer (noisy: a max over it reads a few N m deep on any shift) and its
// clutch-torque estimate; these judge the strategies on what the driveline actually felt.
struct TruthQuality {
  double pre_shift_torque_nm = 0;  // output-shaft torque when the shift began
  double torque_dip_nm = 0;   // output-shaft torque at the shift's start minus its minimum
  double torque_peak_nm = 0;  // its maximum minus the start's
  double clutch_energy_j = 0; // integral of |T_onc slip| over the shift
  // Its part before the controller's inertia phase (fill and torque phase: the on-coming
  // clutch at full slip), J; the rest is the inertia phase's and the lock-up's. Where a
  // strategy's energy differs, this says whether the hand-over or the speed change did it.
  double clutch_energy_to_inertia_j = 0;
  // Its part while the off-going clutch still held (its slip under 1 rad/s): the on-coming
  // clutch at full slip before the speed change could begin, J.
  double clutch_energy_ofg_held_j = 0;
};

struct ShiftRecord {
  controller::ShiftSummary summary;  // what the controller saw and did
  plant::ShiftTruth truth;           // what the plant's physics did (times absolute)
  TruthQuality truth_quality;
  double e_t23_s = 0, e_t34_s = 0;   // model minus detected (3.7)/(3.8)
  double det_err_t23_s = 0, det_err_t34_s = 0;  // detected minus truth
  // The boost's end minus the plant's contact (t23), s: positive while the boost was still
  // on at the contact (the piston driven into the plates at boost pressure). NaN: no contact.
  double over_boost_s = 0;
};

struct ClosedLoopConfig {
  plant::PlantParams plant;
  controller::ControllerParams controller;
  uint64_t seed = 1;
  // Called after each shift the controller completed or aborted (the adapter, learning).
  std::function<void(const ShiftRecord&, controller::ControllerState&, controller::ControllerParams&)> after_shift;
  // Called after every control tick with the plant (truth) and the controller state.
  std::function<void(const plant::PlantSim&, const controller::ControllerState&, const controller::ControllerInputs&)> on_tick;
};

struct ClosedLoopResult {
  std::vector<ShiftRecord> shifts;
  uint64_t rejected_frames = 0;
  protocol::RxCounters controller_rx, plant_rx;
  double sim_s = 0;
};

ClosedLoopResult run_closed_loop(ClosedLoopConfig cfg);

// The learning the controller binary does after each shift (learning.hpp): theta1 (stroke
// pressure) and, every n shifts, theta0 (K1, K2, F0, L2) through the adapter. The adapter state
// lives in the returned hook; `log` (if given) receives it after each update.
// With `store` (a learned-state file) the state is saved after every shift as the binary
// does, and after the shifts listed in `restart_after` (their indices) the learning restarts
// from that file alone, as the binary would after a restart: a fresh adapter from the
// calibration, theta0 and theta1 and the adapter's memory from the file.
struct LearningStore {
  std::string path;
  std::vector<int> restart_after;
  bool drop_adapter_memory = false;  // restart as from a version-1 file (to show what it cost)
};
std::function<void(const ShiftRecord&, controller::ControllerState&, controller::ControllerParams&)> learning_hook(
    controller::AdapterParams params, std::vector<controller::AdapterState>* log = nullptr, bool adapt_theta0 = true,
    LearningStore store = {});

}  // namespace clutch_hil::harness
