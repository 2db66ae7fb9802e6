// What the controller learns from a finished shift, and what of it persists.
//
// After each shift: theta1's stroke pressure joins its average (shaper.hpp, section 3.4),
// the declared contact joins the boost cap's median (shaper.hpp, learn_boost_cap), whether
// the model's t34 held decides the next Region-3 drive in this shift's oil and, after a
// driven shift, that oil's margin (closed_loop.hpp, learn_region3_drive), and
// where both times were detected and modelled the shift is the adapter's evidence for
// theta0 = {K1, K2, F0, L2} (adapter.hpp, section 3.3); when theta0 moves, theta1's stroke
// pressure follows it. The controller binary and the in-process harness run this one
// function, so what a campaign measures is what the binary does.
//
// Persistence (store.hpp): learned_state_of() takes everything the next shift's learning
// depends on (theta0; theta1 with the boost cap's samples and the drive's cells per oil; the
// Jacobian; the adapter's memory: its window of recent shifts, gain schedule, stall
// bookkeeping), and apply_learned_state() puts it back, so a controller restarted between
// two shifts learns exactly as one that was not (LearningTest, bit for bit).
#pragma once
#include <cstdint>
#include <optional>
#include <string>

#include "clutch_hil/controller/adapter.hpp"
#include "clutch_hil/controller/shift_controller.hpp"
#include "clutch_hil/controller/store.hpp"

namespace clutch_hil::controller {

// Learns from the shift just summarised (s.current). theta0 is adapted only with
// adapt_theta0 and the adaptive strategy, from a shift that completed with t23 and t34
// both detected and modelled; returns that shift's evidence when it was used.
std::optional<ShiftEvidence> learn_from_shift(ControllerState& s, ControllerParams& p, AdapterState& a,
                                              const AdapterParams& ap, bool adapt_theta0);

// The state to store after a shift: `shifts` learned from in all, `version` the table's.
LearnedState learned_state_of(const ControllerParams& p, const ControllerState& s, const AdapterState& a,
                              int64_t shifts, int64_t version);

// Puts a stored state back into a controller started from calibration (`a` from
// initial_adapter_state(p.model)), and says in a sentence what it restored. Where the
// file has no adapter memory (version 1), or was written against another calibration of
// K1, K2, F0 or L2, theta0, theta1 and the Jacobian are restored (the Jacobian re-expressed per
// unit of the new calibration) and the adapter's window and schedule start empty. A file
// from before version 3 holds no L2: it starts at the calibration's, and the Jacobian is
// re-learned from the model at the next update.
std::string apply_learned_state(const LearnedState& l, ControllerParams& p, ControllerState& s, AdapterState& a);

}  // namespace clutch_hil::controller
