#include "closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>

#include "clutch_hil/controller/bus_port.hpp"
#include "clutch_hil/controller/learning.hpp"
#include "clutch_hil/controller/store.hpp"
#include "clutch_hil/plant/process.hpp"
#include "clutch_hil/protocol/memory_bus.hpp"

namespace clutch_hil::harness {

ClosedLoopResult run_closed_loop(ClosedLoopConfig cfg) {
  plant::PlantSim sim(cfg.plant, cfg.seed);
  auto bus = protocol::MemoryBus::create("mem0", [&] { return static_cast<int64_t>(std::llround(sim.time_s() * 1e9)); });
  auto plant_end = bus->connect();
  auto ctrl_end = bus->connect();
  plant::PlantBusPort plant_port(sim, plant::RunMode::kLockstep, plant_end.get());
  controller::ControllerBusPort ctrl_port(ctrl_end.get());
  controller::ControllerParams& cp = cfg.controller;
  controller::ControllerState cs = controller::initial_controller_state(cp, 0);
  const int per_frame = static_cast<int>(std::lround(cfg.plant.frame_period_s / cfg.plant.tick_s));
  ClosedLoopResult res;
  size_t truth_seen = 0;
  std::vector<std::pair<controller::ShiftSummary, TruthQuality>> pending;
  TruthQuality quality;
  double last_tick_s = 0;
  bool was_shifting = false;
  while (!sim.done()) {
    plant_port.send_frames();
    const int64_t now = static_cast<int64_t>(std::llround(sim.time_s() * 1e9));
    if (ctrl_port.poll(std::chrono::nanoseconds(0), now) > 0) {
      const controller::ControllerInputs in = ctrl_port.inputs(now, ctrl_port.plant_time_s());
      const controller::ControllerOutputs out = controller::controller_step(cs, in, cp);
      ctrl_port.send_command(out);
      if (cfg.on_tick) cfg.on_tick(sim, cs, in);
      const bool shifting = cs.phase >= controller::Phase::kBoost && cs.phase <= controller::Phase::kLockUp;
      if (shifting) {
        const plant::Outputs o = sim.truth();
        if (!was_shifting) {
          quality = {};
          quality.pre_shift_torque_nm = o.shaft_torque_nm;
        } else {
          quality.torque_dip_nm = std::max(quality.torque_dip_nm, quality.pre_shift_torque_nm - o.shaft_torque_nm);
          quality.torque_peak_nm = std::max(quality.torque_peak_nm, o.shaft_torque_nm - quality.pre_shift_torque_nm);
          const double de_j = std::abs(o.onc.torque_nm * o.onc.slip_radps) * (sim.time_s() - last_tick_s);
          quality.clutch_energy_j += de_j;
          if (cs.phase < controller::Phase::kInertia) quality.clutch_energy_to_inertia_j += de_j;
          if (std::abs(o.ofg.slip_radps) < 1.0) quality.clutch_energy_ofg_held_j += de_j;
        }
      }
      was_shifting = shifting;
      last_tick_s = sim.time_s();
      if (cs.summary_ready) pending.emplace_back(cs.current, quality);
    }
    plant_port.poll_commands(std::chrono::nanoseconds(0));
    for (int i = 0; i < per_frame && !sim.done(); ++i) sim.step();
    // Pair each controller summary with the plant's truth of that shift once it is known.
    while (!pending.empty() && truth_seen < sim.finished_shifts().size()) {
      ShiftRecord rec;
      rec.summary = pending.front().first;
      rec.truth_quality = pending.front().second;
      pending.erase(pending.begin());
      rec.truth = sim.finished_shifts()[truth_seen++];
      const auto& m = rec.summary;
      if (m.t23_hat_s >= 0 && m.t23_s >= 0) rec.e_t23_s = m.t23_hat_s - m.t23_s;
      if (m.t34_hat_s >= 0 && m.t34_s >= 0) rec.e_t34_s = m.t34_hat_s - m.t34_s;
      if (m.t23_s >= 0 && rec.truth.t23_s >= 0) rec.det_err_t23_s = (m.start_s + m.t23_s) - rec.truth.t23_s;
      if (m.t34_s >= 0 && rec.truth.t34_s >= 0) rec.det_err_t34_s = (m.start_s + m.t34_s) - rec.truth.t34_s;
      rec.over_boost_s = rec.truth.t23_s >= 0 ? (m.start_s + m.boost_time_s) - rec.truth.t23_s
                                              : std::numeric_limits<double>::quiet_NaN();
      if (cfg.after_shift) cfg.after_shift(rec, cs, cp);
      res.shifts.push_back(rec);
    }
  }
  res.rejected_frames = ctrl_port.counters().rejected_total() + plant_port.command_counters().rejected_total();
  res.controller_rx = ctrl_port.counters();
  res.plant_rx = plant_port.command_counters();
  res.sim_s = sim.time_s();
  return res;
}

std::function<void(const ShiftRecord&, controller::ControllerState&, controller::ControllerParams&)> learning_hook(
    controller::AdapterParams params, std::vector<controller::AdapterState>* log, bool adapt_theta0, LearningStore store) {
  struct Learner {
    std::optional<controller::AdapterState> adapter;
    std::optional<controller::ClutchModelParams> calibration;  // the model as configured
    int64_t shifts = 0;
  };
  auto l = std::make_shared<Learner>();
  return [=](const ShiftRecord& rec, controller::ControllerState& cs, controller::ControllerParams& cp) {
    if (!l->adapter) {
      l->calibration = cp.model;
      l->adapter = controller::initial_adapter_state(cp.model);
    }
    const bool used = controller::learn_from_shift(cs, cp, *l->adapter, params, adapt_theta0).has_value();
    ++l->shifts;
    if (log && used) log->push_back(*l->adapter);
    if (store.path.empty()) return;
    controller::save_learned_state(store.path, controller::learned_state_of(cp, cs, *l->adapter, l->shifts, l->shifts));
    if (std::find(store.restart_after.begin(), store.restart_after.end(), rec.summary.index) == store.restart_after.end())
      return;
    controller::LoadResult r = controller::load_learned_state(store.path);
    if (r.status != controller::LoadStatus::kOk) throw std::runtime_error(r.message);
    if (store.drop_adapter_memory) r.state->adapter.reset();
    cp.model = *l->calibration;
    l->adapter = controller::initial_adapter_state(cp.model);
    controller::apply_learned_state(*r.state, cp, cs, *l->adapter);
  };
}

}  // namespace clutch_hil::harness
