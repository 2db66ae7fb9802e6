// profile_tcu: the stand-in TCU of profile_tcu.hpp on a real bus, for plant tests.
//
//   profile_tcu --can SPEC --profile CSV [--duration S] [--idle-timeout S]
// Prints the periods answered and every rejected frame by reason at the end.
#include <atomic>
#include <csignal>
#include <cstdio>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "clutch_hil/plant/profile_tcu.hpp"

namespace proto = clutch_hil::protocol;
namespace plant = clutch_hil::plant;

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"stand-in TCU: plays an open-loop profile, answers every plant period"};
  std::string can_spec, profile_path;
  double duration_s = 0, idle_timeout_s = 10;
  app.add_option("--can", can_spec, "CAN bus")->required();
  app.add_option("--profile", profile_path, "profile CSV (time_s,onc_kpa,ofg_kpa)")->required()->check(CLI::ExistingFile);
  app.add_option("--duration", duration_s, "stop after this much plant time, s (0: when the plant says done)");
  app.add_option("--idle-timeout", idle_timeout_s, "stop when the bus is silent this long, s");
  bool lockstep = false;
  app.add_flag("--lockstep", lockstep,
               "the plant waits for each answer: frames are judged on arrival, not on how long this process was "
               "descheduled before reading them");
  CLI11_PARSE(app, argc, argv);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    plant::ProfileTcu tcu(plant::Profile::load(profile_path));
    auto bus = proto::open_transport(can_spec);
    bus->set_filters(plant::ProfileTcu::filters());
    auto last_rx = std::chrono::steady_clock::now();
    while (!g_stop && !tcu.done() && !(duration_s > 0 && tcu.plant_time_s() >= duration_s)) {
      proto::TimedFrame tf;
      const auto st = bus->receive(tf, std::chrono::milliseconds(100));
      if (st == proto::IoStatus::kTimeout) {
        if (std::chrono::duration<double>(std::chrono::steady_clock::now() - last_rx).count() > idle_timeout_s) break;
        continue;
      }
      if (st != proto::IoStatus::kOk) throw std::runtime_error(fmt::format("receive: {} {}", proto::to_string(st), bus->last_error()));
      last_rx = std::chrono::steady_clock::now();
      if (auto cmd = tcu.on_frame(tf, lockstep ? tf.timestamp_ns : std::max(tf.timestamp_ns, bus->now_ns())))
        if (bus->send(*cmd) != proto::IoStatus::kOk) throw std::runtime_error("send failed: " + bus->last_error());
    }
    const proto::RxCounters all = tcu.counters();
    fmt::print("profile_tcu: answered {} periods; frames accepted {}, rejected {}", tcu.answered(), all.accepted, all.rejected_total());
    for (int i = 1; i < proto::kDecodeErrorCount; ++i)
      if (all.rejected[static_cast<size_t>(i)])
        fmt::print(" {}={}", proto::to_string(static_cast<proto::DecodeError>(i)), all.rejected[static_cast<size_t>(i)]);
    fmt::print(", lost {}\n", all.lost_frames);
  } catch (const std::exception& e) {
    fmt::print(stderr, "profile_tcu: {}\n", e.what());
    return 1;
  }
  return 0;
}
