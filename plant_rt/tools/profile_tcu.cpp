// profile_tcu: a stand-in TCU for plant tests and benchmarks. It plays an open-loop
// pressure profile from the start of each shift (the end of the bench reset seen in
// PLANT_Status) and answers every TCM_TorqueObs with a TCU_VfsCmd echoing its plant time,
// which is all a lockstep plant needs. Every received frame goes through the real
// decode and E2E checks; rejections are counted and printed at the end.
//
//   profile_tcu --can SPEC --profile CSV [--duration S] [--idle-timeout S]
#include <atomic>
#include <csignal>
#include <cstdio>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "clutch_hil/plant/bus_frames.hpp"
#include "clutch_hil/plant/profile.hpp"
#include "clutch_hil/protocol/receiver.hpp"
#include "clutch_hil/protocol/transport.hpp"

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
  CLI11_PARSE(app, argc, argv);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    const plant::Profile profile = plant::Profile::load(profile_path);
    auto bus = proto::open_transport(can_spec);
    bus->set_filters({{proto::TcmTorqueObs::kId, 0x7FF}, {proto::PlantStatus::kId, 0x7FF}, {proto::TcmSpeeds::kId, 0x7FF},
                      {proto::EcmEngine::kId, 0x7FF}});
    proto::Receiver<proto::TcmTorqueObs> obs_rx;
    proto::Receiver<proto::PlantStatus> status_rx;
    proto::Receiver<proto::TcmSpeeds> speeds_rx;
    proto::Receiver<proto::EcmEngine> engine_rx;
    uint8_t counter = 0;
    double shift_start_ms = -1;
    bool resetting = true;
    uint64_t answered = 0;
    auto last_rx = std::chrono::steady_clock::now();
    bool done = false;
    while (!g_stop && !done) {
      proto::TimedFrame tf;
      const auto st = bus->receive(tf, std::chrono::milliseconds(100));
      if (st == proto::IoStatus::kTimeout) {
        if (std::chrono::duration<double>(std::chrono::steady_clock::now() - last_rx).count() > idle_timeout_s) break;
        continue;
      }
      if (st != proto::IoStatus::kOk) throw std::runtime_error(fmt::format("receive: {} {}", proto::to_string(st), bus->last_error()));
      last_rx = std::chrono::steady_clock::now();
      const int64_t now = std::max(tf.timestamp_ns, proto::realtime_now_ns());
      switch (tf.frame.id) {
        case proto::PlantStatus::kId:
          if (status_rx.on_frame(tf.frame, tf.timestamp_ns, now) == proto::DecodeError::kNone) {
            const auto sample = status_rx.latest(now);
            const auto& s = sample->value;
            resetting = s.sequence_reset != 0;
            if (resetting) shift_start_ms = -1;
            if (s.sequence_done) done = true;
          }
          break;
        case proto::TcmSpeeds::kId: speeds_rx.on_frame(tf.frame, tf.timestamp_ns, now); break;
        case proto::EcmEngine::kId: engine_rx.on_frame(tf.frame, tf.timestamp_ns, now); break;
        case proto::TcmTorqueObs::kId: {
          if (obs_rx.on_frame(tf.frame, tf.timestamp_ns, now) != proto::DecodeError::kNone) break;
          const double t_ms = obs_rx.latest(now)->value.plant_sim_time_ms;
          if (!resetting && shift_start_ms < 0) shift_start_ms = t_ms;
          const double since_s = shift_start_ms < 0 ? 0.0 : (t_ms - shift_start_ms) * 1e-3;
          const auto pt = profile.at(since_s);
          proto::TcuVfsCmd cmd;
          cmd.onc_pressure_cmd_kpa = shift_start_ms < 0 ? 0.0 : pt.onc_pa / 1e3;
          cmd.ofg_pressure_cmd_kpa = pt.ofg_pa / 1e3;
          cmd.plant_time_echo_ms = static_cast<double>(plant::plant_time_echo_raw(t_ms * 1e-3)) * 0.01;
          proto::CanFrame f;
          proto::encode(cmd, counter, f);
          counter = static_cast<uint8_t>((counter + 1) % 15);
          if (bus->send(f) != proto::IoStatus::kOk) throw std::runtime_error("send failed: " + bus->last_error());
          ++answered;
          if (duration_s > 0 && t_ms * 1e-3 >= duration_s) done = true;
          break;
        }
        default: break;
      }
    }
    proto::RxCounters all;
    all += obs_rx.counters();
    all += status_rx.counters();
    all += speeds_rx.counters();
    all += engine_rx.counters();
    fmt::print("profile_tcu: answered {} periods; frames accepted {}, rejected {}", answered, all.accepted, all.rejected_total());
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
