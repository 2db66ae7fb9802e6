// The plant process's loops, apart from argument parsing, so that tests, benchmarks and
// in-process campaigns run exactly what the plant_rt binary runs:
//   realtime: ticks on an absolute clock (clock_nanosleep TIMER_ABSTIME); commands taken
//             as they arrive; wake-up jitter, compute time and late ticks measured.
//   lockstep: sends one frame period's frames stamped with the plant time, waits for the
//             TCU_VfsCmd echoing that time, then advances. Deterministic for a seed.
//   openloop: plays a pressure profile instead of listening to a controller.
// Truth (every tick) and timing (every second) go to LCM when an LCM instance is given.
#pragma once
#include <atomic>
#include <chrono>
#include <optional>
#include <string>

#include "clutch_hil/plant/profile.hpp"
#include "clutch_hil/plant/sim.hpp"
#include "clutch_hil/protocol/receiver.hpp"
#include "clutch_hil/protocol/transport.hpp"
#include "clutch_hil_messages.hpp"

namespace lcm {
class LCM;
}

namespace clutch_hil::plant {

enum class RunMode : int { kRealtime = 0, kLockstep = 1, kOpenloop = 2 };  // as PLANT_Status.PlantMode
const char* to_string(RunMode m);

struct RunOptions {
  RunMode mode = RunMode::kLockstep;
  double duration_s = 0;             // 0: until the test sequence ends
  double lockstep_timeout_s = 2.0;   // longest wait for a command
  double start_timeout_s = 30.0;     // longest wait for the first command
  const Profile* profile = nullptr;  // openloop
  const std::atomic<bool>* stop = nullptr;
};

struct RunReport {
  int exit_code = 0;       // 0 ok, 3 lockstep timeout, 1 other failure
  std::string error;
  double sim_s = 0, wall_s = 0;
  IntegratorStats integrator;
  long mode_switches = 0;
  int64_t ticks = 0, late_ticks = 0;
  double wake_p50_s = 0, wake_p99_s = 0, wake_p999_s = 0, wake_max_s = 0;
  double compute_p50_s = 0, compute_p99_s = 0, compute_max_s = 0;
  int64_t frames_sent = 0;
  protocol::RxCounters commands;
};

RunReport run_plant(PlantSim& sim, protocol::Transport* bus, lcm::LCM* lcm, const RunOptions& opt);

// The plant's side of the bus: sends each frame period's frames (TCM_TorqueObs last, with
// the plant time) and takes the VFS commands through the real decode and E2E checks.
// Used by run_plant and by in-process harnesses.
class PlantBusPort {
 public:
  PlantBusPort(PlantSim& sim, RunMode mode, protocol::Transport* bus);
  void send_frames();
  // Reads every pending command (waiting up to `wait` for the first); applies the newest
  // accepted one to the simulator and returns its plant-time echo.
  std::optional<uint32_t> poll_commands(std::chrono::nanoseconds wait);
  int64_t frames_sent() const { return frames_sent_; }
  const protocol::RxCounters& command_counters() const { return cmd_rx_.counters(); }

 private:
  template <typename M>
  void send(const M& m, uint8_t& counter);
  PlantSim& sim_;
  RunMode mode_;
  protocol::Transport* bus_;
  int engine_every_, status_every_;
  int64_t frame_index_ = 0;
  uint8_t ctr_speeds_ = 0, ctr_engine_ = 0, ctr_status_ = 0, ctr_obs_ = 0;
  int64_t frames_sent_ = 0;
  protocol::Receiver<protocol::TcuVfsCmd> cmd_rx_;
};
// The human summary plant_rt prints on exit.
std::string format_report(const RunReport& r, const PlantSim& sim, RunMode mode);

}  // namespace clutch_hil::plant
