#include "clutch_hil/plant/process.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>

#include "clutch_hil/plant/bus_frames.hpp"
#include "clutch_hil/plant_timing_t.hpp"
#include "clutch_hil/plant_truth_t.hpp"
#include "clutch_hil/protocol/spread.hpp"

namespace clutch_hil::plant {
namespace proto = clutch_hil::protocol;

const char* to_string(RunMode m) {
  return m == RunMode::kRealtime ? "realtime" : m == RunMode::kLockstep ? "lockstep" : "openloop";
}

namespace {

int64_t mono_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

using proto::Spread;
using proto::spread;

}  // namespace

PlantBusPort::PlantBusPort(PlantSim& sim, RunMode mode, proto::Transport* bus) : sim_(sim), mode_(mode), bus_(bus) {
  const FrameSchedule sch = make_schedule(sim.params());
  engine_every_ = sch.engine_every;
  status_every_ = sch.status_every;
  if (bus_) bus_->set_filters({{proto::TcuVfsCmd::kId, 0x7FF}});
}

void PlantBusPort::send_frames() {
  if (!bus_) return;
  const int64_t k = frame_index_++;
  send(speeds_message(sim_), ctr_speeds_);
  if (k % engine_every_ == 0) send(engine_message(sim_), ctr_engine_);
  if (k % status_every_ == 0) send(status_message(sim_, static_cast<int>(mode_)), ctr_status_);
  send(observer_message(sim_), ctr_obs_);  // last: it carries the plant time
}

std::optional<uint32_t> PlantBusPort::poll_commands(std::chrono::nanoseconds wait) {
  std::optional<uint32_t> echo;
  if (!bus_) return echo;
  for (;;) {
    proto::TimedFrame tf;
    const auto st = bus_->receive(tf, wait);
    if (st == proto::IoStatus::kTimeout) break;
    if (st != proto::IoStatus::kOk)
      throw std::runtime_error(fmt::format("CAN receive on {}: {} {}", bus_->describe(), proto::to_string(st), bus_->last_error()));
    wait = std::chrono::nanoseconds(0);
    if (tf.frame.id != proto::TcuVfsCmd::kId) continue;
    // In lockstep the TCU's answer is judged on arrival: the plant waits for it, so how long
    // this process was descheduled before reading it says nothing about the command (its
    // echo ties it to the period). In real time its age is what a real plant would see.
    const int64_t now = mode_ == RunMode::kLockstep ? tf.timestamp_ns : std::max(tf.timestamp_ns, bus_->now_ns());
    if (cmd_rx_.on_frame(tf.frame, tf.timestamp_ns, now) == proto::DecodeError::kNone) {
      const auto s = cmd_rx_.latest(now);
      sim_.set_command(s->value.onc_pressure_cmd_kpa * 1e3, s->value.ofg_pressure_cmd_kpa * 1e3);
      echo = echo_raw_of(s->value);
    }
  }
  return echo;
}

template <typename M>
void PlantBusPort::send(const M& m, uint8_t& counter) {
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
    timespec ts{0, 100'000};
    nanosleep(&ts, nullptr);  // transmit queue full (a loaded bus): retry shortly
  }
  throw std::runtime_error(fmt::format("CAN send on {}: transmit queue stays full", bus_->describe()));
}

namespace {

class Shell {
 public:
  Shell(PlantSim& sim, RunMode mode, proto::Transport* bus, lcm::LCM* lcm)
      : sim_(sim), mode_(mode), lcm_(lcm), port_(sim, mode, bus) {
    ticks_per_frame_ = static_cast<int>(std::lround(sim.params().frame_period_s / sim.params().tick_s));
    window_start_ns_ = mono_ns();
  }

  int ticks_per_frame() const { return ticks_per_frame_; }

  void send_frames() { port_.send_frames(); }
  std::optional<uint32_t> poll_commands(std::chrono::nanoseconds wait) { return port_.poll_commands(wait); }

  void step(double wake_s) {
    const int64_t c0 = mono_ns();
    sim_.step();
    publish_truth();
    const double compute = static_cast<double>(mono_ns() - c0) * 1e-9;
    wake_.push_back(wake_s);
    compute_.push_back(compute);
    if (wake_s + compute > sim_.params().tick_s) ++late_;
    publish_timing(false);
  }

  void publish_timing(bool force) {
    const int64_t now = mono_ns();
    if (!force && now - window_start_ns_ < 1'000'000'000) return;
    const size_t from = window_from_;
    const Spread w = spread({wake_.begin() + static_cast<long>(from), wake_.end()});
    const Spread c = spread({compute_.begin() + static_cast<long>(from), compute_.end()});
    if (lcm_) {
      clutch_hil::plant_timing_t m{};
      m.utime = proto::realtime_now_ns() / 1000;
      m.mode = to_string(mode_);
      m.ticks = static_cast<int64_t>(wake_.size() - from);
      m.late_ticks = late_ - late_at_window_;
      m.tick_s = sim_.params().tick_s;
      m.wakeup_jitter_p50_s = w.p50;
      m.wakeup_jitter_p99_s = w.p99;
      m.wakeup_jitter_max_s = w.max;
      m.compute_p50_s = c.p50;
      m.compute_p99_s = c.p99;
      m.compute_max_s = c.max;
      const double wall = static_cast<double>(now - window_start_ns_) * 1e-9;
      m.speed_vs_realtime = wall > 0 ? (sim_.time_s() - window_start_sim_) / wall : 0;
      const auto st = sim_.integrator_stats();
      m.cvode_steps = st.steps;
      m.cvode_rhs_evals = st.rhs_evals;
      m.mode_switches = sim_.mode_switches();
      m.frames_sent = port_.frames_sent();
      m.commands_accepted = static_cast<int64_t>(port_.command_counters().accepted);
      m.commands_rejected = static_cast<int64_t>(port_.command_counters().rejected_total());
      lcm_->publish("PLANT_TIMING", &m);
    }
    window_from_ = wake_.size();
    late_at_window_ = late_;
    window_start_ns_ = now;
    window_start_sim_ = sim_.time_s();
  }

  RunReport report(double wall_s) const {
    RunReport r;
    r.sim_s = sim_.time_s();
    r.wall_s = wall_s;
    r.integrator = sim_.integrator_stats();
    r.mode_switches = sim_.mode_switches();
    r.ticks = static_cast<int64_t>(wake_.size());
    r.late_ticks = late_;
    const Spread w = spread(wake_), c = spread(compute_);
    r.wake_p50_s = w.p50;
    r.wake_p99_s = w.p99;
    r.wake_p999_s = w.p999;
    r.wake_max_s = w.max;
    r.compute_p50_s = c.p50;
    r.compute_p99_s = c.p99;
    r.compute_max_s = c.max;
    r.frames_sent = port_.frames_sent();
    r.commands = port_.command_counters();
    return r;
  }

 private:
  void publish_truth() {
    if (!lcm_) return;
    const Outputs o = sim_.truth();
    const State& x = sim_.state();
    const ShiftTruth& sh = sim_.current_shift();
    clutch_hil::plant_truth_t t{};
    t.utime = proto::realtime_now_ns() / 1000;
    t.sim_time_us = static_cast<int64_t>(std::llround(sim_.time_s() * 1e6));
    t.sequence_index = sim_.sequence_index();
    t.onc_cmd_pa = sim_.onc_cmd_pa();
    t.onc_supply_pa = o.onc.supply_pa;
    t.onc_chamber_pa = o.onc.chamber_pa;
    t.onc_piston_m = x[ix::kOncX];
    t.onc_piston_v_mps = x[ix::kOncV];
    const ClutchParams& c = sim_.params().onc;
    const double vc = chamber_capacity_m3(c, x[ix::kOncX]);
    t.onc_line_fill = std::clamp(1.0 - (vc - x[ix::kOncVolume]) / c.drainable_m3, 0.0, 1.0);
    t.onc_region = static_cast<int8_t>(o.onc.region);
    t.onc_capacity_nm = o.onc.capacity_nm;
    t.onc_torque_nm = o.onc.torque_nm;
    t.ofg_cmd_pa = sim_.ofg_cmd_pa();
    t.ofg_chamber_pa = o.ofg.chamber_pa;
    t.ofg_capacity_nm = o.ofg.capacity_nm;
    t.ofg_torque_nm = o.ofg.torque_nm;
    t.onc_locked = sim_.modes().onc == FrictionMode::kLocked;
    t.ofg_locked = sim_.modes().ofg == FrictionMode::kLocked;
    t.engine_speed_radps = x[ix::kEngine];
    t.turbine_speed_radps = x[ix::kTurbine];
    t.output_speed_radps = x[ix::kOutput];
    t.wheel_speed_radps = x[ix::kWheel];
    t.engine_torque_nm = o.engine_torque_nm;
    t.turbine_torque_nm = o.turbine_torque_nm;
    t.output_torque_nm = o.shaft_torque_nm;
    t.vehicle_speed_mps = x[ix::kWheel] * sim_.params().driveline.wheel_radius_m;
    t.oil_temp_c = sim_.params().oil.temperature_c;
    t.t23_us = sh.t23_s < 0 ? -1 : static_cast<int64_t>(std::llround(sh.t23_s * 1e6));
    t.t34_us = sh.t34_s < 0 ? -1 : static_cast<int64_t>(std::llround(sh.t34_s * 1e6));
    lcm_->publish("PLANT_TRUTH", &t);
  }

  PlantSim& sim_;
  RunMode mode_;
  lcm::LCM* lcm_;
  PlantBusPort port_;
  int ticks_per_frame_ = 2;
  std::vector<double> wake_, compute_;
  int64_t late_ = 0, late_at_window_ = 0;
  size_t window_from_ = 0;
  int64_t window_start_ns_ = 0;
  double window_start_sim_ = 0;
};

}  // namespace

RunReport run_plant(PlantSim& sim, proto::Transport* bus, lcm::LCM* lcm, const RunOptions& opt) {
  Shell sh(sim, opt.mode, bus, lcm);
  const int per_frame = sh.ticks_per_frame();
  const int64_t wall0 = mono_ns();
  auto stopped = [&] { return opt.stop && opt.stop->load(); };
  auto finished = [&] { return stopped() || sim.done() || (opt.duration_s > 0 && sim.time_s() >= opt.duration_s - 1e-9); };
  RunReport failure;
  try {
    if (opt.mode == RunMode::kLockstep) {
      if (!bus) throw std::runtime_error("lockstep needs a CAN bus");
      bool first = true;
      while (!finished()) {
        sh.send_frames();
        const uint32_t want = plant_time_echo_raw(sim.time_s());
        const int64_t t_start = mono_ns();
        const double limit = first ? opt.start_timeout_s : opt.lockstep_timeout_s;
        int64_t last_resend = t_start;
        bool answered = false;
        while (!answered && !stopped()) {
          const auto echo = sh.poll_commands(std::chrono::milliseconds(20));
          if (echo && *echo == want) answered = true;
          const int64_t now = mono_ns();
          if (!answered && static_cast<double>(now - t_start) * 1e-9 > limit) {
            RunReport r = sh.report(static_cast<double>(mono_ns() - wall0) * 1e-9);
            r.exit_code = 3;
            r.error = fmt::format("lockstep: no TCU_VfsCmd answering plant time {:.2f} ms within {} s (is the controller running on {}?)",
                                  sim.time_s() * 1e3, limit, bus->describe());
            return r;
          }
          // Repeat the period's frames while no answer comes: until the controller is up,
          // and whenever a frame was lost or refused on the way (a peer descheduled past a
          // frame's timeout refuses it as stale, and lockstep would wait for ever).
          if (!answered && now - last_resend > 200'000'000) {
            sh.send_frames();
            last_resend = now;
          }
        }
        first = false;
        for (int i = 0; i < per_frame && !stopped(); ++i) sh.step(0.0);
      }
    } else if (opt.mode == RunMode::kOpenloop) {
      if (!opt.profile) throw std::runtime_error("openloop needs a profile");
      while (!finished()) {
        const bool resetting = sim.phase() == SequencePhase::kResetting;
        const double since = resetting ? 0.0 : sim.time_s() - sim.current_shift().start_s;
        const ProfilePoint pt = opt.profile->at(since);
        sim.set_command(resetting ? 0.0 : pt.onc_pa, pt.ofg_pa);
        if (sim.tick() % per_frame == 0) sh.send_frames();
        sh.step(0.0);
      }
    } else {
      if (!bus) throw std::runtime_error("realtime needs a CAN bus");
      timespec next;
      clock_gettime(CLOCK_MONOTONIC, &next);
      const int64_t period_ns = static_cast<int64_t>(std::llround(sim.params().tick_s * 1e9));
      while (!finished()) {
        next.tv_nsec += period_ns;
        while (next.tv_nsec >= 1'000'000'000) {
          next.tv_nsec -= 1'000'000'000;
          ++next.tv_sec;
        }
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
        const int64_t woke = mono_ns();
        const int64_t due = int64_t{next.tv_sec} * 1'000'000'000 + next.tv_nsec;
        sh.poll_commands(std::chrono::nanoseconds(0));
        sh.step(static_cast<double>(woke - due) * 1e-9);
        if (sim.tick() % per_frame == 0) sh.send_frames();
      }
    }
  } catch (const std::exception& e) {
    RunReport r = sh.report(static_cast<double>(mono_ns() - wall0) * 1e-9);
    r.exit_code = 1;
    r.error = e.what();
    return r;
  }
  sh.publish_timing(true);
  return sh.report(static_cast<double>(mono_ns() - wall0) * 1e-9);
}

std::string format_report(const RunReport& r, const PlantSim& sim, RunMode mode) {
  std::string s;
  if (!r.error.empty()) s += fmt::format("plant_rt: {}\n", r.error);
  s += fmt::format("plant_rt: {:.3f} s simulated in {:.3f} s wall ({:.1f}x real time), mode {}\n", r.sim_s, r.wall_s,
                   r.wall_s > 0 ? r.sim_s / r.wall_s : 0.0, to_string(mode));
  s += fmt::format("plant_rt: CVODE {} steps, {} RHS evaluations, {} roots, {} mode switches\n", r.integrator.steps,
                   r.integrator.rhs_evals, r.integrator.root_returns, r.mode_switches);
  if (mode == RunMode::kRealtime)
    s += fmt::format("plant_rt: {} ticks, {} late; wake-up jitter p50 {:.1f} us p99 {:.1f} us p99.9 {:.1f} us max {:.1f} us; "
                     "compute p50 {:.1f} us p99 {:.1f} us max {:.1f} us\n",
                     r.ticks, r.late_ticks, r.wake_p50_s * 1e6, r.wake_p99_s * 1e6, r.wake_p999_s * 1e6, r.wake_max_s * 1e6,
                     r.compute_p50_s * 1e6, r.compute_p99_s * 1e6, r.compute_max_s * 1e6);
  s += fmt::format("plant_rt: frames sent {}, commands accepted {}, rejected {}", r.frames_sent, r.commands.accepted,
                   r.commands.rejected_total());
  for (int i = 1; i < proto::kDecodeErrorCount; ++i)
    if (r.commands.rejected[static_cast<size_t>(i)])
      s += fmt::format(" {}={}", proto::to_string(static_cast<proto::DecodeError>(i)), r.commands.rejected[static_cast<size_t>(i)]);
  s += "\n";
  for (const auto& sh : sim.finished_shifts())
    s += fmt::format("plant_rt: shift {:3d}: t23 {:+.4f} s, t34 {:+.4f} s, lock-up {:+.4f} s after start{}\n", sh.index,
                     sh.t23_s < 0 ? -1 : sh.t23_s - sh.start_s, sh.t34_s < 0 ? -1 : sh.t34_s - sh.start_s,
                     sh.lockup_s < 0 ? -1 : sh.lockup_s - sh.start_s, sh.timed_out ? " (timed out)" : "");
  return s;
}

}  // namespace clutch_hil::plant
