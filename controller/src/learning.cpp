#include "clutch_hil/controller/learning.hpp"

#include <cmath>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <string>
#include <vector>

namespace clutch_hil::controller {

std::optional<ShiftEvidence> learn_from_shift(ControllerState& s, ControllerParams& p, AdapterState& a,
                                              const AdapterParams& ap, bool adapt_theta0) {
  const ShiftSummary& m = s.current;
  s.theta1 = learn_stroke_pressure(s.theta1, s.p_s_samples, s.shaper, p.shaper);
  // The contact as declared in the loop, not the record's refined one: the refinement's
  // window runs on into the hard rise of an over-boosted contact and reads it ~10 ms late.
  if (!m.aborted) s.theta1 = learn_boost_cap(s.theta1, s.contact_samples_s, s.shaper, m.t23_declared_s, p.model, p.shaper);
  // Whether the next shift may drive Region 3 by the model (its t34 held), and how hard.
  s.theta1 = learn_region3_drive(s.theta1, m, p.loops);
  if (!adapt_theta0 || !p.shaper.adaptive || m.aborted || m.t23_s < 0 || m.t34_s < 0 || m.t23_hat_s < 0 || m.t34_hat_s < 0)
    return std::nullopt;
  const ShiftEvidence ev = shift_evidence(m, p.dt_s);
  const Theta0 before = a.u;
  a = adapter_update(a, ev, p.model, ap);
  if (a.u != before && p.shaper.learn_p_s) s.theta1 = follow_theta0(s.theta1, s.p_s_samples, p.model);
  return ev;
}

LearnedState learned_state_of(const ControllerParams& p, const ControllerState& s, const AdapterState& a,
                              int64_t shifts, int64_t version) {
  LearnedState l;
  l.k1 = p.model.k1_fill;
  l.k2 = p.model.k2_fill;
  l.f0_n = p.model.f0_n;
  l.stroke_m = region2_stroke_m(p.model);
  l.eps_s_pa = s.theta1.eps_s_pa;
  l.p_s_pa = s.theta1.p_s_pa;
  l.s2_paps = s.theta1.s2_paps;
  l.p_s_samples_pa = s.p_s_samples;
  l.boost_cap_s = s.theta1.boost_cap_s;
  l.region3_drive_cells = s.theta1.region3_drive_cells;
  l.contact_samples_s = s.contact_samples_s;
  l.jacobian = a.jac.j;
  l.covariance[0] = a.jac.p[0];
  l.covariance[1] = a.jac.p[1];
  l.shifts = shifts;
  l.table_version = version;
  AdapterMemory& mem = l.adapter.emplace();
  mem.calibration = a.calibration;
  mem.u = a.u;
  mem.u_prev = a.u_prev;
  mem.e_prev = a.e_prev;
  mem.has_prev = a.has_prev;
  mem.jacobian_ready = a.jacobian_ready;
  mem.jacobian_updates = a.jac.updates;
  mem.f0_identified = a.f0_identified;
  mem.f0_identified_u = a.f0_identified_u;
  mem.updates = a.updates;
  mem.stalled = a.stalled;
  mem.resets = a.resets;
  mem.gain_origin = a.gain_origin;
  mem.best_error_s = a.best_error_s;
  mem.pending = a.pending;
  mem.active = a.active;
  mem.window = a.window;
  return l;
}

std::string apply_learned_state(const LearnedState& l, ControllerParams& p, ControllerState& s, AdapterState& a) {
  s.theta1.eps_s_pa = l.eps_s_pa;
  s.theta1.p_s_pa = l.p_s_pa;
  s.theta1.s2_paps = l.s2_paps;
  s.p_s_samples = l.p_s_samples_pa;
  s.theta1.boost_cap_s = l.boost_cap_s;
  s.theta1.region3_drive_cells = l.region3_drive_cells;
  s.contact_samples_s = l.contact_samples_s;
  // A file from before version 3 holds no L2 (stroke_m 0, its calibration's 0): L2 starts
  // at this calibration's, and the Jacobian, which has no column for it, is learned afresh
  // from the model at the next update.
  const bool has_stroke = l.stroke_m > 0;
  const bool same_calibration = l.adapter && l.adapter->calibration.head<3>() == a.calibration.head<3>() &&
                                (!has_stroke || l.adapter->calibration[3] == a.calibration[3]);
  std::string note;
  if (same_calibration) {
    const AdapterMemory& mem = *l.adapter;
    a.u = mem.u;
    a.u_prev = mem.u_prev;
    a.e_prev = mem.e_prev;
    a.has_prev = mem.has_prev;
    a.jacobian_ready = mem.jacobian_ready;
    a.jac.j = l.jacobian;
    a.jac.p[0] = l.covariance[0];
    a.jac.p[1] = l.covariance[1];
    a.jac.updates = mem.jacobian_updates;
    a.f0_identified = mem.f0_identified;
    a.f0_identified_u = mem.f0_identified_u;
    a.updates = mem.updates;
    a.stalled = mem.stalled;
    a.resets = mem.resets;
    a.gain_origin = mem.gain_origin;
    a.best_error_s = mem.best_error_s;
    a.pending = mem.pending;
    a.active = mem.active;
    a.window = mem.window;
    note = fmt::format("adapter memory restored ({} shifts in its window, {} updates)", a.window.size(), a.updates);
    if (!has_stroke) {
      a.jacobian_ready = false;
      note += "; a file without the stroke length L2: L2 from the calibration, the Jacobian re-learned from the model";
    }
  } else {
    a.u = Theta0(l.k1 / a.calibration[0], l.k2 / a.calibration[1], l.f0_n / a.calibration[2],
                 has_stroke ? l.stroke_m / a.calibration[3] : 1.0);
    // A stored F0 learned from shifts is where the inertia phase's average stood: the next
    // shifts' values join it rather than replace it.
    if (l.shifts > 0) {
      a.f0_identified = true;
      a.f0_identified_u = a.u[2];
    }
    if (has_stroke && l.jacobian.cwiseAbs().maxCoeff() > 0) {
      // J is in seconds per unit of theta0 / calibration: per unit of another calibration
      // its columns scale by new / old (and each row's covariance with them).
      const Theta0 c = l.adapter ? Theta0(a.calibration.cwiseQuotient(l.adapter->calibration)) : Theta0::Ones();
      a.jac.j = l.jacobian * c.asDiagonal();
      for (int r = 0; r < 2; ++r) a.jac.p[r] = c.asDiagonal() * l.covariance[r] * c.asDiagonal();
      a.jacobian_ready = true;
    }
    note = l.adapter ? "the calibration of K1, K2, F0, L2 changed since the file was written: the adapter's window and "
                       "schedule start empty"
                     : "a version-1 file: the adapter's window and schedule start empty";
  }
  apply_theta0(a, p.model);
  if (!l.region3_drive_cells.empty()) {
    std::vector<std::string> cells;
    for (const Region3DriveCell& c : l.region3_drive_cells)
      cells.push_back(fmt::format("{} {}, margin {}", std::isnan(c.oil_c) ? std::string("any oil") : fmt::format("{:.0f} degC", c.oil_c),
                                  c.trusted ? "trusted" : "not trusted",
                                  c.margin_pa < 0 ? std::string("not learned") : fmt::format("{:.0f} kPa", c.margin_pa / 1e3)));
    note += fmt::format("; the Region-3 drive by oil: {}", fmt::join(cells, "; "));
  }
  return note;
}

}  // namespace clutch_hil::controller
