// controller: the TCU process. It needs only the frames of protocol/clutch_hil.dbc, so the
// same binary points at vcan0, at a socketcand bus or at a real transmission's can0.
//
//   controller [--config FILE] --can SPEC [--lcm URL] [--store FILE] [--baseline]
//              [--listen-only] [--lockstep] [--duration S]
//
// It ticks on each TCM_TorqueObs (the frame that closes a plant period), or, in real time,
// after 20 ms without one (then with stale inputs: the sequencer goes to its safe state;
// with --lockstep frame ages are judged in the plant's time instead), answers
// with TCU_VfsCmd (echoing the plant time, which lockstep plants wait for) and sends
// TCU_Status every 10 ms. Per tick it publishes the estimator state on LCM, per shift a
// summary; the learned state is loaded at start and saved after every shift.
#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>

#include "clutch_hil/protocol/spread.hpp"

#include "clutch_hil/adaptation_record_t.hpp"
#include "clutch_hil/controller/adapter.hpp"
#include "clutch_hil/controller/bus_port.hpp"
#include "clutch_hil/controller/config.hpp"
#include "clutch_hil/controller/learning.hpp"
#include "clutch_hil/controller/store.hpp"
#include "clutch_hil/estimator_state_t.hpp"
#include "clutch_hil/protocol/transport.hpp"
#include "clutch_hil/shift_summary_t.hpp"

namespace ctl = clutch_hil::controller;
namespace proto = clutch_hil::protocol;

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }


}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"clutch-hil controller (TCU): adaptive clutch-fill control over CAN"};
  std::string config_path, can_spec, lcm_url, store_path;
  bool baseline = false, listen_only = false, no_adapt = false, lockstep = false;
  int adapt_every = 1;
  std::string jacobian_method = "kalman";
  double duration_s = 0, idle_timeout_s = 0;
  app.add_option("--config", config_path, "controller config (TOML)")->check(CLI::ExistingFile);
  app.add_option("--can", can_spec, "CAN bus: vcan0, can0, socketcand://HOST:PORT/BUS")->required();
  app.add_option("--lcm", lcm_url, "LCM URL for estimator state and shift summaries");
  app.add_option("--store", store_path, "learned-state file (loaded at start, saved after each shift)");
  app.add_flag("--baseline", baseline, "the calibrated fixed strategy instead of the adaptive one");
  app.add_flag("--listen-only", listen_only, "never transmit (replay of a recorded bus)");
  app.add_flag("--lockstep", lockstep,
               "the plant waits for each answer: time is the plant's alone (frame ages judged in plant time, no "
               "wall-clock watchdog); also for replaying a lockstep run's log");
  app.add_flag("--no-adapt", no_adapt, "keep theta0 (K1, K2, F0, L2) fixed; theta1 still learns");
  // The adapter's settings come from [adapter] in --config; these flags, when given, win.
  ctl::AdapterParams adapt;
  int adapt_window = adapt.window_shifts;
  double k_prior_s = adapt.k_prior_s;
  app.add_option("--adapt-every", adapt_every, "update theta0 every N shifts (adapter.every_n_shifts)")
      ->check(CLI::Range(1, 100));
  app.add_option("--jacobian", jacobian_method, "Jacobian learner (adapter.jacobian)")
      ->check(CLI::IsMember({"kalman", "rls", "lms"}));
  app.add_option("--adapt-window", adapt_window,
                 "theta0 steps on the mean error of the last N shifts, each re-evaluated at the current theta0 (1: the "
                 "last shift's, as the thesis; adapter.window_shifts)")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  app.add_option("--k-prior", k_prior_s, "K1, K2 pulled toward the calibration, s per unit of log (0: none; adapter.k_prior)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  app.add_option("--duration", duration_s, "stop after this much plant time, s (0: when the plant says done)");
  app.add_option("--idle-timeout", idle_timeout_s, "stop when no plant period arrives for this long, s (0: never)");
  CLI11_PARSE(app, argc, argv);

  ctl::ControllerParams params;
  std::unique_ptr<proto::Transport> bus;
  std::unique_ptr<lcm::LCM> lcm;
  try {
    if (!config_path.empty()) ctl::load_controller_config(config_path, params, adapt);
    if (app.count("--adapt-every")) adapt.every_n_shifts = adapt_every;
    if (app.count("--adapt-window")) adapt.window_shifts = adapt_window;
    if (app.count("--k-prior")) adapt.k_prior_s = k_prior_s;
    if (app.count("--jacobian")) adapt.jacobian.method = *ctl::jacobian_method_named(jacobian_method);
    if (baseline) params.shaper.adaptive = false;
    bus = proto::open_transport(can_spec);
    if (!lcm_url.empty()) {
      lcm = std::make_unique<lcm::LCM>(lcm_url);
      if (!lcm->good()) throw std::runtime_error(fmt::format("cannot open LCM at '{}'", lcm_url));
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "controller: {}\n", e.what());
    return 1;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  ctl::ControllerState state = ctl::initial_controller_state(params, 0);
  ctl::AdapterState adapter = ctl::initial_adapter_state(params.model);
  int64_t learned_shifts = 0, version = 0;
  if (!store_path.empty()) {
    const ctl::LoadResult r = ctl::load_learned_state(store_path);
    if (r.status == ctl::LoadStatus::kOk) {
      const std::string restored = ctl::apply_learned_state(*r.state, params, state, adapter);
      learned_shifts = r.state->shifts;
      version = r.state->table_version;
      fmt::print(stderr, "controller: learned state v{} from {} shifts loaded from {}; {}\n", version, learned_shifts,
                 store_path, restored);
    } else {
      fmt::print(stderr, "controller: {}\n", r.message);
      if (r.status != ctl::LoadStatus::kMissing) {
        state.faults |= ctl::fault::kStoreRefused;
        try {
          fmt::print(stderr, "controller: the refused file is kept as {}; starting from calibration\n", ctl::preserve_refused(store_path));
        } catch (const std::exception& e) {
          fmt::print(stderr, "controller: {}; the learned state will not be saved\n", e.what());
          store_path.clear();
        }
      }
    }
  }

  // Saved after each shift off the control loop's thread; a failed save is reported and
  // flagged (TCU_Status.FaultFlags), and the controller goes on shifting.
  std::unique_ptr<ctl::LearnedStateWriter> writer;
  if (!store_path.empty()) writer = std::make_unique<ctl::LearnedStateWriter>(store_path);
  auto report_store_errors = [&] {
    if (!writer) return;
    for (const std::string& e : writer->errors()) {
      fmt::print(stderr, "controller: {}; the learned state in memory is kept and saved again after the next shift\n", e);
      state.faults |= ctl::fault::kStoreWriteFailed;
    }
  };
  try {
    ctl::ControllerBusPort port(bus.get(), lockstep ? ctl::PortClock::kPlantPeriods : ctl::PortClock::kTransport);
    fmt::print(stderr, "controller: on {}, strategy {}{}\n", bus->describe(), params.shaper.adaptive ? "adaptive" : "calibrated baseline",
               listen_only ? ", listen-only" : "");
    int64_t ticks = 0, shifts = 0, aborted = 0;
    auto last_tick = std::chrono::steady_clock::now();
    auto last_period = last_tick;
    bool plant_done = false, seen_plant = false;
    double last_plant_time_s = -1;
    std::vector<float> compute_us;  // controller_step per tick (4 bytes a tick: hours fit)
    ctl::ControllerOutputs last_out;
    while (!g_stop && !plant_done) {
      const int periods = port.poll(std::chrono::milliseconds(5), bus->now_ns());
      if (periods > 0) last_period = std::chrono::steady_clock::now();
      if (idle_timeout_s > 0 && std::chrono::duration<double>(std::chrono::steady_clock::now() - last_period).count() > idle_timeout_s) {
        fmt::print(stderr, "controller: no plant period for {} s: stopping\n", idle_timeout_s);
        break;
      }
      // Real time: a tick at least every 20 ms even without frames, so a silent plant is
      // noticed (stale inputs: safe state). In lockstep the plant's time stands still then.
      const bool watchdog = !lockstep && std::chrono::steady_clock::now() - last_tick > std::chrono::milliseconds(20);
      if (periods == 0 && !watchdog) continue;
      last_tick = std::chrono::steady_clock::now();
      // A plant period repeated by a lockstep plant (its answer got lost): answer again
      // with the same command, without advancing the controller a second time.
      if (periods > 0 && seen_plant && port.plant_time_s() == last_plant_time_s) {
        if (!listen_only) port.send_command(last_out);
        continue;
      }
      last_plant_time_s = port.plant_time_s();
      const int64_t now = lockstep ? port.plant_time_ns() : bus->now_ns();
      const ctl::ControllerInputs in = port.inputs(now, port.plant_time_s());
      const auto c0 = std::chrono::steady_clock::now();
      const ctl::ControllerOutputs out = ctl::controller_step(state, in, params);
      compute_us.push_back(std::chrono::duration<float, std::micro>(std::chrono::steady_clock::now() - c0).count());
      last_out = out;
      // Before the first plant period there is no plant time to answer: stay silent (the
      // outputs are the safe state anyway) rather than answer with a meaningless echo.
      seen_plant = seen_plant || periods > 0;
      if (!listen_only && seen_plant) {
        port.send_command(out);
        if (ticks % 5 == 0) port.send_status(out, params.shaper.adaptive ? 0 : 1, version);
      }
      ++ticks;
      if (lcm) {
        clutch_hil::estimator_state_t e{};
        e.utime = proto::realtime_now_ns() / 1000;
        e.plant_time_us = static_cast<int64_t>(std::llround(in.t_s * 1e6));
        e.shift_index = state.current.index;
        e.shift_phase = static_cast<int8_t>(out.phase);
        e.region = static_cast<int8_t>(out.region);
        e.onc_cmd_pa = out.onc_pa;
        e.ofg_cmd_pa = out.ofg_pa;
        e.x_hat_m = state.est.x_m;
        e.p_hat_pa = state.est.p_pa;
        e.clutch_torque_nm = state.onc_torque_est_nm;
        e.torque_ratio = in.observer_torque_nm / std::max(1.0, params.driveline.ratio_1 * state.turbine_torque_est_nm);
        e.speed_ratio = in.turbine_radps / std::max(1.0, in.output_radps);
        auto us = [&](double t) { return t < 0 ? int64_t{-1} : static_cast<int64_t>(std::llround(t * 1e6)); };
        e.t23_hat_us = us(state.est.t23_s);
        e.t34_hat_us = us(state.est.t34_s);
        e.t23_us = us(state.detector.t23_s);
        e.t34_us = us(state.detector.t34_s);
        e.fault_flags = out.faults;
        lcm->publish("ESTIMATOR_STATE", &e);
      }
      if (state.summary_ready) {
        const ctl::ShiftSummary& m = state.current;
        ++shifts;
        if (m.aborted) ++aborted;
        // theta1 from every shift; theta0 every n shifts, from shifts where both times were detected.
        // What the adaptation record compares (not a copy of the state: its window holds the
        // last shifts' command histories).
        const ctl::Theta0 u_before = adapter.u;
        const int updates_before = adapter.updates, resets_before = adapter.resets;
        const std::optional<ctl::ShiftEvidence> used = ctl::learn_from_shift(state, params, adapter, adapt, !no_adapt);
        ++learned_shifts;
        ++version;
        if (used) {
          const ctl::ShiftEvidence& ev = *used;
          if (lcm && adapter.updates != updates_before) {
            clutch_hil::adaptation_record_t rec{};
            rec.utime = proto::realtime_now_ns() / 1000;
            rec.update_index = adapter.updates;
            rec.shift_index = m.index;
            rec.e[0] = ev.e[0];
            rec.e[1] = ev.e[1];
            for (int i = 0; i < ctl::kTheta0Size; ++i) {
              rec.theta_before[i] = u_before[i] * adapter.calibration[i];
              rec.theta_after[i] = adapter.u[i] * adapter.calibration[i];
              rec.active_bounds[i] = static_cast<int8_t>(adapter.active[i]);
              for (int r = 0; r < 2; ++r) rec.jacobian[r][i] = adapter.jac.j(r, i);
            }
            rec.method = ctl::to_string(adapt.jacobian.method);
            rec.jacobian_reset = adapter.resets != resets_before;
            lcm->publish("ADAPTATION", &rec);
          }
        }
        fmt::print("shift {:3d}: {} t23 model {:+.3f} / detected {:+.3f} s, t34 model {:+.3f} / detected {:+.3f} s, "
                   "shift {:.3f} s, P_s {:.1f} kPa{}, Region-3 drive {}{}, K1 {:.3g}, K2 {:.3g}, F0 {:.0f} N, L2 {:.3f} mm, dip {:.0f} N m, "
                   "peak {:.0f} N m, flare {:.1f} rad/s{}\n",
                   m.index, m.aborted ? "ABORTED" : "ok", m.t23_hat_s, m.t23_s, m.t34_hat_s, m.t34_s, m.shift_time_s,
                   state.theta1.p_s_pa / 1e3, m.fill_overdue ? " (fill overdue: approach)" : "",
                   m.region3_driven ? fmt::format("{:.0f} kPa", m.region3_drive_margin_pa / 1e3) : std::string("off"),
                   m.torque_phase_to_plates ? ", torque phase to the plates" : "",
                   params.model.k1_fill, params.model.k2_fill, params.model.f0_n,
                   1e3 * ctl::region2_stroke_m(params.model),
                   m.torque_dip_nm, m.torque_peak_nm, m.turbine_flare_radps, m.aborted ? " (" + m.abort_reason + ")" : "");
        std::fflush(stdout);
        if (lcm) {
          clutch_hil::shift_summary_t sm{};
          sm.utime = proto::realtime_now_ns() / 1000;
          sm.shift_index = m.index;
          sm.aborted = m.aborted;
          sm.abort_reason = m.abort_reason;
          sm.e_t23_s = (m.t23_hat_s >= 0 && m.t23_s >= 0) ? m.t23_hat_s - m.t23_s : 0;
          sm.e_t34_s = (m.t34_hat_s >= 0 && m.t34_s >= 0) ? m.t34_hat_s - m.t34_s : 0;
          sm.boost_time_s = m.boost_time_s;
          sm.stroke_pressure_pa = m.stroke_pressure_pa;
          sm.fill_overdue = m.fill_overdue;
          sm.region3_drive_pa = m.region3_driven ? m.region3_drive_margin_pa : 0;
          sm.torque_phase_to_plates = m.torque_phase_to_plates;
          sm.shift_time_s = m.shift_time_s;
          sm.fill_delay_s = m.fill_delay_s;
          sm.torque_dip_nm = m.torque_dip_nm;
          sm.torque_peak_nm = m.torque_peak_nm;
          sm.turbine_flare_radps = m.turbine_flare_radps;
          sm.clutch_energy_j = m.clutch_energy_j;
          sm.k1 = params.model.k1_fill;
          sm.k2 = params.model.k2_fill;
          sm.f0_n = params.model.f0_n;
          sm.stroke_m = ctl::region2_stroke_m(params.model);
          lcm->publish("SHIFT_SUMMARY", &sm);
        }
        if (writer) writer->submit(ctl::learned_state_of(params, state, adapter, learned_shifts, version));
      }
      report_store_errors();
      if (duration_s > 0 && in.t_s >= duration_s) break;
      plant_done = port.sequence_done();
    }
    if (writer) {
      writer->flush();
      report_store_errors();
      fmt::print(stderr, "controller: learned state saved {} times to {}\n", writer->written(), writer->path());
    }
    const auto c = port.counters();
    fmt::print(stderr, "controller: {} ticks, {} shifts ({} aborted); frames accepted {}, rejected {}, dropped {}", ticks,
               shifts, aborted, c.accepted, c.rejected_total(), bus->dropped_frames());
    for (int i = 1; i < proto::kDecodeErrorCount; ++i)
      if (c.rejected[static_cast<size_t>(i)])
        fmt::print(stderr, " {}={}", proto::to_string(static_cast<proto::DecodeError>(i)), c.rejected[static_cast<size_t>(i)]);
    fmt::print(stderr, "\n");
    if (!compute_us.empty()) {
      const proto::Spread c = proto::spread({compute_us.begin(), compute_us.end()});
      fmt::print(stderr, "controller: compute per tick p50 {:.1f} us, p99 {:.1f} us, p99.9 {:.1f} us, max {:.1f} us\n",
                 c.p50, c.p99, c.p999, c.max);
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "controller: {}\n", e.what());
    return 1;
  }
  return 0;
}
