// plant_rt: the plant process. Speaks CAN exactly as the transmission's sensors, torque
// observer and engine ECU would (frames of protocol/clutch_hil.dbc), takes the VFS
// pressure commands, and publishes truth and timing on LCM.
//
//   plant_rt [--config FILE] [--can vcan0|socketcand://H:P/BUS] [--lcm URL]
//            [--mode realtime|lockstep|openloop] [--profile CSV] [--seed N] [--duration S]
//
// realtime: ticks on an absolute clock (clock_nanosleep TIMER_ABSTIME), commands taken as
//           they arrive; reports wake-up jitter, compute time and late ticks.
// lockstep: sends one frame period's frames stamped with the plant time, waits for the
//           TCU_VfsCmd that echoes that time, then advances. Deterministic for a seed.
// openloop: plays a pressure profile (--profile) instead of listening to a controller,
//           as fast as it can; frames still go out when --can is given.
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>

#include "clutch_hil/plant/bus_frames.hpp"
#include "clutch_hil/plant/config.hpp"
#include "clutch_hil/plant/profile.hpp"
#include "clutch_hil/plant/sim.hpp"
#include "clutch_hil/plant_timing_t.hpp"
#include "clutch_hil/plant_truth_t.hpp"
#include "clutch_hil/protocol/receiver.hpp"
#include "clutch_hil/protocol/transport.hpp"

namespace plant = clutch_hil::plant;
namespace proto = clutch_hil::protocol;

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

int64_t mono_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

enum class Mode { kRealtime, kLockstep, kOpenloop };
const char* mode_name(Mode m) { return m == Mode::kRealtime ? "realtime" : m == Mode::kLockstep ? "lockstep" : "openloop"; }

struct Timing {
  std::vector<double> wake, compute;
  int64_t late = 0, ticks = 0;
  int64_t window_start_ns = mono_ns();
  double window_start_sim = 0;
};

class PlantProcess {
 public:
  PlantProcess(plant::PlantSim& sim, Mode mode, proto::Transport* bus, lcm::LCM* lcm)
      : sim_(sim), mode_(mode), bus_(bus), lcm_(lcm), schedule_(plant::make_schedule(sim.params())) {
    ticks_per_frame_ = static_cast<int>(std::lround(sim.params().frame_period_s / sim.params().tick_s));
    if (bus_) bus_->set_filters({{proto::TcuVfsCmd::kId, 0x7FF}});
  }

  // Sends the frames due at the current plant time (which must be a frame boundary).
  void send_frames() {
    if (!bus_) return;
    const int64_t k = frame_index_++;
    send(plant::speeds_message(sim_), ctr_speeds_);
    if (k % schedule_.engine_every == 0) send(plant::engine_message(sim_), ctr_engine_);
    if (k % schedule_.status_every == 0) send(plant::status_message(sim_, static_cast<int>(mode_)), ctr_status_);
    send(plant::observer_message(sim_), ctr_obs_);  // last: it carries the plant time
  }

  // Reads every pending command frame (waiting up to `wait`); returns the echo of the
  // newest accepted one, if any.
  std::optional<uint32_t> poll_commands(std::chrono::nanoseconds wait) {
    std::optional<uint32_t> echo;
    if (!bus_) return echo;
    for (;;) {
      proto::TimedFrame tf;
      const auto st = bus_->receive(tf, wait);
      if (st == proto::IoStatus::kTimeout) break;
      if (st != proto::IoStatus::kOk) {
        throw std::runtime_error(fmt::format("CAN receive on {}: {} {}", bus_->describe(), proto::to_string(st), bus_->last_error()));
      }
      wait = std::chrono::nanoseconds(0);
      if (tf.frame.id != proto::TcuVfsCmd::kId) continue;
      // Receive timestamps and processing time on one clock (the frame's own).
      if (cmd_rx_.on_frame(tf.frame, tf.timestamp_ns, std::max(tf.timestamp_ns, proto::realtime_now_ns())) ==
          proto::DecodeError::kNone) {
        const auto s = cmd_rx_.latest(tf.timestamp_ns);
        sim_.set_command(s->value.onc_pressure_cmd_kpa * 1e3, s->value.ofg_pressure_cmd_kpa * 1e3);
        echo = plant::echo_raw_of(s->value);
      }
    }
    return echo;
  }

  void publish_truth() {
    if (!lcm_) return;
    const plant::Outputs o = sim_.truth();
    const plant::State& x = sim_.state();
    const plant::ShiftTruth& sh = sim_.current_shift();
    clutch_hil::plant_truth_t t{};
    t.utime = proto::realtime_now_ns() / 1000;
    t.sim_time_us = static_cast<int64_t>(std::llround(sim_.time_s() * 1e6));
    t.sequence_index = sim_.sequence_index();
    t.onc_cmd_pa = sim_.onc_cmd_pa();
    t.onc_supply_pa = o.onc.supply_pa;
    t.onc_chamber_pa = o.onc.chamber_pa;
    t.onc_piston_m = x[plant::ix::kOncX];
    t.onc_piston_v_mps = x[plant::ix::kOncV];
    const auto& c = sim_.params().onc;
    const double vc = plant::chamber_capacity_m3(c, x[plant::ix::kOncX]);
    t.onc_line_fill = std::clamp(1.0 - (vc - x[plant::ix::kOncVolume]) / c.drainable_m3, 0.0, 1.0);
    t.onc_region = static_cast<int8_t>(o.onc.region);
    t.onc_capacity_nm = o.onc.capacity_nm;
    t.onc_torque_nm = o.onc.torque_nm;
    t.ofg_cmd_pa = sim_.ofg_cmd_pa();
    t.ofg_chamber_pa = o.ofg.chamber_pa;
    t.ofg_capacity_nm = o.ofg.capacity_nm;
    t.ofg_torque_nm = o.ofg.torque_nm;
    t.onc_locked = sim_.modes().onc == plant::FrictionMode::kLocked;
    t.ofg_locked = sim_.modes().ofg == plant::FrictionMode::kLocked;
    t.engine_speed_radps = x[plant::ix::kEngine];
    t.turbine_speed_radps = x[plant::ix::kTurbine];
    t.output_speed_radps = x[plant::ix::kOutput];
    t.wheel_speed_radps = x[plant::ix::kWheel];
    t.engine_torque_nm = o.engine_torque_nm;
    t.turbine_torque_nm = o.turbine_torque_nm;
    t.output_torque_nm = o.shaft_torque_nm;
    t.vehicle_speed_mps = x[plant::ix::kWheel] * sim_.params().driveline.wheel_radius_m;
    t.oil_temp_c = sim_.params().oil.temperature_c;
    t.t23_us = sh.t23_s < 0 ? -1 : static_cast<int64_t>(std::llround(sh.t23_s * 1e6));
    t.t34_us = sh.t34_s < 0 ? -1 : static_cast<int64_t>(std::llround(sh.t34_s * 1e6));
    lcm_->publish("PLANT_TRUTH", &t);
  }

  void publish_timing(Timing& tm, bool force) {
    const int64_t now = mono_ns();
    if (!force && now - tm.window_start_ns < 1'000'000'000) return;
    clutch_hil::plant_timing_t m{};
    m.utime = proto::realtime_now_ns() / 1000;
    m.mode = mode_name(mode_);
    m.ticks = tm.ticks;
    m.late_ticks = tm.late;
    m.tick_s = sim_.params().tick_s;
    m.wakeup_jitter_p50_s = percentile(tm.wake, 0.5);
    m.wakeup_jitter_p99_s = percentile(tm.wake, 0.99);
    m.wakeup_jitter_max_s = tm.wake.empty() ? 0 : *std::max_element(tm.wake.begin(), tm.wake.end());
    m.compute_p50_s = percentile(tm.compute, 0.5);
    m.compute_p99_s = percentile(tm.compute, 0.99);
    m.compute_max_s = tm.compute.empty() ? 0 : *std::max_element(tm.compute.begin(), tm.compute.end());
    const double wall = static_cast<double>(now - tm.window_start_ns) * 1e-9;
    m.speed_vs_realtime = wall > 0 ? (sim_.time_s() - tm.window_start_sim) / wall : 0;
    const auto st = sim_.integrator_stats();
    m.cvode_steps = st.steps;
    m.cvode_rhs_evals = st.rhs_evals;
    m.mode_switches = sim_.mode_switches();
    m.frames_sent = frames_sent_;
    m.commands_accepted = static_cast<int64_t>(cmd_rx_.counters().accepted);
    m.commands_rejected = static_cast<int64_t>(cmd_rx_.counters().rejected_total());
    if (lcm_) lcm_->publish("PLANT_TIMING", &m);
    last_timing_ = m;
    all_wake_.insert(all_wake_.end(), tm.wake.begin(), tm.wake.end());
    all_compute_.insert(all_compute_.end(), tm.compute.begin(), tm.compute.end());
    total_late_ += tm.late;
    total_ticks_ += tm.ticks;
    tm = Timing{};
    tm.window_start_sim = sim_.time_s();
  }

  void print_summary(double wall_s) const {
    const auto st = sim_.integrator_stats();
    fmt::print(stderr, "plant_rt: {} s simulated in {:.3f} s wall ({:.1f}x real time), mode {}\n", sim_.time_s(), wall_s,
               wall_s > 0 ? sim_.time_s() / wall_s : 0.0, mode_name(mode_));
    fmt::print(stderr, "plant_rt: CVODE {} steps, {} RHS evaluations, {} roots, {} mode switches\n", st.steps,
               st.rhs_evals, st.root_returns, sim_.mode_switches());
    if (mode_ == Mode::kRealtime)
      fmt::print(stderr, "plant_rt: {} ticks, {} late; wake-up jitter p50 {:.1f} us p99 {:.1f} us max {:.1f} us; compute p50 {:.1f} us p99 {:.1f} us max {:.1f} us\n",
                 total_ticks_, total_late_, percentile(all_wake_, 0.5) * 1e6, percentile(all_wake_, 0.99) * 1e6,
                 all_wake_.empty() ? 0 : *std::max_element(all_wake_.begin(), all_wake_.end()) * 1e6,
                 percentile(all_compute_, 0.5) * 1e6, percentile(all_compute_, 0.99) * 1e6,
                 all_compute_.empty() ? 0 : *std::max_element(all_compute_.begin(), all_compute_.end()) * 1e6);
    const auto& c = cmd_rx_.counters();
    fmt::print(stderr, "plant_rt: frames sent {}, commands accepted {}, rejected {}", frames_sent_, c.accepted, c.rejected_total());
    for (int i = 1; i < proto::kDecodeErrorCount; ++i)
      if (c.rejected[static_cast<size_t>(i)])
        fmt::print(stderr, " {}={}", proto::to_string(static_cast<proto::DecodeError>(i)), c.rejected[static_cast<size_t>(i)]);
    fmt::print(stderr, "\n");
    for (const auto& s : sim_.finished_shifts())
      fmt::print(stderr, "plant_rt: shift {:3d}: t23 {:+.4f} s, t34 {:+.4f} s, lock-up {:+.4f} s after start{}\n", s.index,
                 s.t23_s < 0 ? -1 : s.t23_s - s.start_s, s.t34_s < 0 ? -1 : s.t34_s - s.start_s,
                 s.lockup_s < 0 ? -1 : s.lockup_s - s.start_s, s.timed_out ? " (timed out)" : "");
  }

  int ticks_per_frame() const { return ticks_per_frame_; }
  void record(Timing& tm, double wake_s, double compute_s) {
    tm.wake.push_back(wake_s);
    tm.compute.push_back(compute_s);
    ++tm.ticks;
    if (wake_s + compute_s > sim_.params().tick_s) ++tm.late;
  }

 private:
  template <typename M>
  void send(const M& m, uint8_t& counter) {
    proto::CanFrame f;
    proto::encode(m, counter, f);
    counter = static_cast<uint8_t>((counter + 1) % 15);
    for (int attempt = 0; attempt < 50; ++attempt) {
      const auto st = bus_->send(f);
      if (st == proto::IoStatus::kOk) {
        ++frames_sent_;
        return;
      }
      if (st != proto::IoStatus::kBusy)
        throw std::runtime_error(fmt::format("CAN send on {}: {} {}", bus_->describe(), proto::to_string(st), bus_->last_error()));
      struct timespec ts{0, 100'000};
      nanosleep(&ts, nullptr);  // transmit queue full (a real bus at load): retry shortly
    }
    throw std::runtime_error(fmt::format("CAN send on {}: transmit queue stays full", bus_->describe()));
  }

  plant::PlantSim& sim_;
  Mode mode_;
  proto::Transport* bus_;
  lcm::LCM* lcm_;
  plant::FrameSchedule schedule_;
  int ticks_per_frame_ = 2;
  int64_t frame_index_ = 0;
  uint8_t ctr_speeds_ = 0, ctr_engine_ = 0, ctr_status_ = 0, ctr_obs_ = 0;
  int64_t frames_sent_ = 0;
  proto::Receiver<proto::TcuVfsCmd> cmd_rx_;
  clutch_hil::plant_timing_t last_timing_{};
  std::vector<double> all_wake_, all_compute_;
  int64_t total_late_ = 0, total_ticks_ = 0;
};

}  // namespace


int main(int argc, char** argv) {
  CLI::App app{"clutch-hil plant: clutch hydraulics and driveline on CVODE, over CAN"};
  std::string config_path, can_spec, lcm_url, mode_name_s = "lockstep", profile_path;
  uint64_t seed = 1;
  double duration_s = 0, lockstep_timeout_s = 2.0, start_timeout_s = 30.0;
  int rt_priority = 0;
  bool print_config = false;
  app.add_option("--config", config_path, "plant config (TOML); defaults when absent")->check(CLI::ExistingFile);
  app.add_option("--can", can_spec, "CAN bus: vcan0, can0, socketcand://HOST:PORT/BUS");
  app.add_option("--lcm", lcm_url, "LCM URL for truth and timing (e.g. file:///tmp/x.lcmlog?mode=w)");
  app.add_option("--mode", mode_name_s, "realtime | lockstep | openloop")->check(CLI::IsMember({"realtime", "lockstep", "openloop"}));
  app.add_option("--profile", profile_path, "open-loop command profile (CSV: time_s,onc_kpa,ofg_kpa)")->check(CLI::ExistingFile);
  app.add_option("--seed", seed, "seed of the sensor noise");
  app.add_option("--duration", duration_s, "stop after this much simulated time, s (0: when the sequence ends)")->check(CLI::NonNegativeNumber);
  app.add_option("--lockstep-timeout", lockstep_timeout_s, "lockstep: longest wait for a command, s")->check(CLI::PositiveNumber);
  app.add_option("--start-timeout", start_timeout_s, "lockstep: longest wait for the first command, s")->check(CLI::PositiveNumber);
  app.add_option("--rt-priority", rt_priority, "realtime: SCHED_FIFO priority (1..99) with mlockall, when permitted")->check(CLI::Range(0, 99));
  app.add_flag("--print-config", print_config, "print the effective configuration (TOML) and exit");
  CLI11_PARSE(app, argc, argv);
  const Mode mode = mode_name_s == "realtime" ? Mode::kRealtime : mode_name_s == "lockstep" ? Mode::kLockstep : Mode::kOpenloop;

  plant::PlantParams params;
  std::optional<plant::Profile> profile;
  std::unique_ptr<proto::Transport> bus;
  std::unique_ptr<lcm::LCM> lcm;
  try {
    if (!config_path.empty()) params = plant::load_plant_config(config_path);
    if (print_config) {
      fmt::print("{}", plant::dump_plant_config(params));
      return 0;
    }
    if (mode == Mode::kOpenloop) {
      if (profile_path.empty()) throw std::runtime_error("--mode openloop needs --profile");
      profile = plant::Profile::load(profile_path);
    }
    if (mode != Mode::kOpenloop && can_spec.empty()) throw std::runtime_error(fmt::format("--mode {} needs --can", mode_name_s));
    if (!can_spec.empty()) bus = proto::open_transport(can_spec);
    if (!lcm_url.empty()) {
      lcm = std::make_unique<lcm::LCM>(lcm_url);
      if (!lcm->good()) throw std::runtime_error(fmt::format("cannot open LCM at '{}'", lcm_url));
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "plant_rt: {}\n", e.what());
    return 1;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  if (mode == Mode::kRealtime && rt_priority > 0) {
    sched_param sp{};
    sp.sched_priority = rt_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) fmt::print(stderr, "plant_rt: SCHED_FIFO not permitted here; running SCHED_OTHER\n");
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) fmt::print(stderr, "plant_rt: mlockall not permitted here\n");
  }

  try {
    plant::PlantSim sim(params, seed);
    PlantProcess proc(sim, mode, bus.get(), lcm.get());
    const double tick = params.tick_s;
    const int per_frame = proc.ticks_per_frame();
    const int64_t wall0 = mono_ns();
    Timing tm;
    auto finished = [&] { return g_stop || sim.done() || (duration_s > 0 && sim.time_s() >= duration_s - 1e-9); };
    fmt::print(stderr, "plant_rt: mode {}, bus {}, seed {}, {} shifts at {:.0f} % pedal, oil {:.0f} degC\n", mode_name_s,
               bus ? bus->describe() : "none", seed, params.sequence.repetitions, params.sequence.pedal * 100,
               params.oil.temperature_c);

    if (mode == Mode::kLockstep) {
      bool first = true;
      while (!finished()) {
        proc.send_frames();
        const uint32_t want = plant::plant_time_echo_raw(sim.time_s());
        const int64_t t_start = mono_ns();
        const double limit = first ? start_timeout_s : lockstep_timeout_s;
        int64_t last_resend = t_start;
        bool answered = false;
        while (!answered && !g_stop) {
          auto echo = proc.poll_commands(std::chrono::milliseconds(20));
          if (echo && *echo == want) answered = true;
          const int64_t now = mono_ns();
          if (!answered && static_cast<double>(now - t_start) * 1e-9 > limit) {
            fmt::print(stderr, "plant_rt: lockstep: no TCU_VfsCmd answering plant time {:.2f} ms within {} s (is the controller running on {}?)\n",
                       sim.time_s() * 1e3, limit, bus->describe());
            proc.print_summary(static_cast<double>(mono_ns() - wall0) * 1e-9);
            return 3;
          }
          // Until the controller is up, repeat the first period's frames.
          if (!answered && first && now - last_resend > 200'000'000) {
            proc.send_frames();
            last_resend = now;
          }
        }
        first = false;
        for (int i = 0; i < per_frame && !g_stop; ++i) {
          const int64_t c0 = mono_ns();
          sim.step();
          proc.publish_truth();
          proc.record(tm, 0, static_cast<double>(mono_ns() - c0) * 1e-9);
        }
        proc.publish_timing(tm, false);
      }
    } else if (mode == Mode::kOpenloop) {
      while (!finished()) {
        const auto& sh = sim.current_shift();
        const double since = sim.phase() == plant::SequencePhase::kResetting ? 0.0 : sim.time_s() - sh.start_s;
        const auto pt = profile->at(since);
        sim.set_command(sim.phase() == plant::SequencePhase::kResetting ? 0.0 : pt.onc_pa, pt.ofg_pa);
        if (sim.tick() % per_frame == 0) proc.send_frames();
        const int64_t c0 = mono_ns();
        sim.step();
        proc.publish_truth();
        proc.record(tm, 0, static_cast<double>(mono_ns() - c0) * 1e-9);
        proc.publish_timing(tm, false);
      }
    } else {
      timespec next;
      clock_gettime(CLOCK_MONOTONIC, &next);
      const int64_t period_ns = static_cast<int64_t>(std::llround(tick * 1e9));
      while (!finished()) {
        next.tv_nsec += period_ns;
        while (next.tv_nsec >= 1'000'000'000) {
          next.tv_nsec -= 1'000'000'000;
          ++next.tv_sec;
        }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
        const int64_t woke = mono_ns();
        const int64_t due = int64_t{next.tv_sec} * 1'000'000'000 + next.tv_nsec;
        proc.poll_commands(std::chrono::nanoseconds(0));
        sim.step();
        if (sim.tick() % per_frame == 0) proc.send_frames();
        proc.publish_truth();
        proc.record(tm, static_cast<double>(woke - due) * 1e-9, static_cast<double>(mono_ns() - woke) * 1e-9);
        proc.publish_timing(tm, false);
      }
    }
    proc.publish_timing(tm, true);
    proc.print_summary(static_cast<double>(mono_ns() - wall0) * 1e-9);
  } catch (const std::exception& e) {
    fmt::print(stderr, "plant_rt: {}\n", e.what());
    return 1;
  }
  return 0;
}
