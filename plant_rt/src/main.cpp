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

#include <atomic>
#include <csignal>
#include <cstdio>
#include <memory>
#include <optional>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>

#include "clutch_hil/plant/config.hpp"
#include "clutch_hil/plant/process.hpp"
#include "clutch_hil/plant/profile.hpp"
#include "clutch_hil/plant/sim.hpp"
#include "clutch_hil/protocol/transport.hpp"

namespace plant = clutch_hil::plant;
namespace proto = clutch_hil::protocol;

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }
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
  const plant::RunMode mode = mode_name_s == "realtime"   ? plant::RunMode::kRealtime
                              : mode_name_s == "lockstep" ? plant::RunMode::kLockstep
                                                          : plant::RunMode::kOpenloop;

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
    if (mode == plant::RunMode::kOpenloop) {
      if (profile_path.empty()) throw std::runtime_error("--mode openloop needs --profile");
      profile = plant::Profile::load(profile_path);
    }
    if (mode != plant::RunMode::kOpenloop && can_spec.empty()) throw std::runtime_error(fmt::format("--mode {} needs --can", mode_name_s));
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

  if (mode == plant::RunMode::kRealtime && rt_priority > 0) {
    sched_param sp{};
    sp.sched_priority = rt_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) fmt::print(stderr, "plant_rt: SCHED_FIFO not permitted here; running SCHED_OTHER\n");
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) fmt::print(stderr, "plant_rt: mlockall not permitted here\n");
  }

  try {
    plant::PlantSim sim(params, seed);
    fmt::print(stderr, "plant_rt: mode {}, bus {}, seed {}, {} shifts at {:.0f} % pedal, oil {:.0f} degC\n", mode_name_s,
               bus ? bus->describe() : "none", seed, params.sequence.repetitions, params.sequence.pedal * 100,
               params.oil.temperature_c);
    plant::RunOptions opt;
    opt.mode = mode;
    opt.duration_s = duration_s;
    opt.lockstep_timeout_s = lockstep_timeout_s;
    opt.start_timeout_s = start_timeout_s;
    opt.profile = profile ? &*profile : nullptr;
    opt.stop = &g_stop;
    const plant::RunReport report = plant::run_plant(sim, bus.get(), lcm.get(), opt);
    fmt::print(stderr, "{}", plant::format_report(report, sim, mode));
    return report.exit_code;
  } catch (const std::exception& e) {
    fmt::print(stderr, "plant_rt: {}\n", e.what());
    return 1;
  }
}
