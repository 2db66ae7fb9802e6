// chil-proto: the protocol layer from the command line.
//
//   chil-proto busload [--bitrate BPS]          worst-case bus load of the DBC's frames
//   chil-proto samples [--count N] [--seed S]   encoded sample frames + their values (JSON lines)
//   chil-proto decode  [FILE|-]                 can-utils log lines -> decoded JSON lines
//   chil-proto send    --bus SPEC ID#DATA...    send frames on a bus
//   chil-proto dump    --bus SPEC [-n N]        print received frames as a candump -L log
//   chil-proto hub     [--bind ADDR] [--port P] socketcand hub (stands in for vcan)
//   chil-proto lcm-publish --url URL [--count N]  publish one of each trace type N times
//
// Errors (bad frame text, unknown interface, unreachable hub) are printed naming what was
// wrong, with exit code 1; usage errors exit 2.
#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <thread>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>

#include "clutch_hil/adaptation_record_t.hpp"
#include "clutch_hil/estimator_state_t.hpp"
#include "clutch_hil/plant_truth_t.hpp"
#include "clutch_hil/protocol/frame_log.hpp"
#include "clutch_hil/protocol/socketcand.hpp"
#include "clutch_hil/protocol/spread.hpp"
#include "clutch_hil/protocol/transport.hpp"
#include "clutch_hil/shift_summary_t.hpp"
#include "clutch_hil_messages.hpp"

namespace proto = clutch_hil::protocol;
using nlohmann::json;

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

// Worst-case length in bits of a classic CAN data frame with bit stuffing, including the
// 3-bit interframe space (standard ID: 8n + 47 + floor((34 + 8n - 1) / 4)).
int worst_case_bits(int dlc, bool extended) {
  const int fixed = extended ? 67 : 47;
  const int stuffable = (extended ? 54 : 34) + 8 * dlc;
  return 8 * dlc + fixed + (stuffable - 1) / 4;
}

int cmd_busload(long bitrate) {
  double total = 0;
  fmt::print("{:<14} {:>5} {:>4} {:>9} {:>10} {:>8}\n", "message", "id", "dlc", "period_ms", "bits/frame", "load_%");
  for (const proto::MessageInfo* m : proto::all_messages()) {
    const int bits = worst_case_bits(m->dlc, false);
    const double load = 100.0 * bits * (1000.0 / m->cycle_time_ms) / static_cast<double>(bitrate);
    total += load;
    fmt::print("{:<14} 0x{:03X} {:>4} {:>9} {:>10} {:>8.2f}\n", m->name, m->id, m->dlc, m->cycle_time_ms, bits, load);
  }
  fmt::print("bus load (worst-case bit stuffing) at {} bit/s: {:.2f} %\n", bitrate, total);
  return total < 50.0 ? 0 : 1;
}

// Sample values spread over each signal's DBC range, ends included, plus values beyond
// it (flagged) so that saturation is exercised too.
int cmd_samples(int count, unsigned seed) {
  std::mt19937_64 rng(seed);
  for (int k = 0; k < count; ++k) {
    for (const proto::MessageInfo* m : proto::all_messages()) {
      std::vector<double> v;
      for (const auto& s : m->signals) {
        const double u = std::uniform_real_distribution<double>(0.0, 1.0)(rng);
        double x = s.minimum + u * (s.maximum - s.minimum);
        if (k == 0) x = s.minimum;
        if (k == 1) x = s.maximum;
        if (s.scale == 1.0 && s.offset == 0.0) x = std::round(x);
        v.push_back(x);
      }
      proto::CanFrame f;
      proto::EncodeReport rep;
      proto::encode_any(m->id, v, static_cast<uint8_t>(k % 15), f, rep);
      std::vector<double> back;
      uint8_t ctr = 0;
      const auto err = proto::decode_any(f, back, ctr);
      json sig = json::object();
      for (size_t i = 0; i < back.size(); ++i) sig[m->signals[i].name] = back[i];
      json j{{"message", m->name},
             {"frame", proto::format_frame_text(f)},
             {"counter", ctr},
             {"decode", std::string(proto::to_string(err))},
             {"saturated", rep.saturated_mask},
             {"signals", sig}};
      std::cout << j.dump() << "\n";
    }
  }
  return 0;
}

int cmd_decode(const std::string& path) {
  std::ifstream file;
  std::istream* in = &std::cin;
  if (path != "-") {
    file.open(path);
    if (!file) {
      fmt::print(stderr, "chil-proto decode: cannot open '{}'\n", path);
      return 1;
    }
    in = &file;
  }
  std::string line;
  int lineno = 0, bad = 0;
  while (std::getline(*in, line)) {
    ++lineno;
    if (line.empty()) continue;
    std::string err;
    auto lf = proto::parse_log_line(line, err);
    if (!lf) {
      fmt::print(stderr, "chil-proto decode: line {}: {}\n", lineno, err);
      ++bad;
      continue;
    }
    std::vector<double> values;
    uint8_t ctr = 0;
    const auto e = proto::decode_any(lf->frame, values, ctr);
    json j{{"line", lineno}, {"id", lf->frame.id}, {"status", std::string(proto::to_string(e))}};
    if (const auto* m = proto::find_message(lf->frame.id)) {
      j["message"] = m->name;
      if (e == proto::DecodeError::kNone) {
        json sig = json::object();
        for (size_t i = 0; i < values.size(); ++i) sig[m->signals[i].name] = values[i];
        j["signals"] = sig;
        j["counter"] = ctr;
      }
    }
    std::cout << j.dump() << "\n";
  }
  return bad ? 1 : 0;
}

int cmd_send(const std::string& bus, const std::vector<std::string>& frames, int gap_ms) {
  auto t = proto::open_transport(bus);
  for (const auto& text : frames) {
    proto::CanFrame f;
    std::string err;
    if (!proto::parse_frame_text(text, f, err)) {
      fmt::print(stderr, "chil-proto send: {}\n", err);
      return 1;
    }
    const auto st = t->send(f);
    if (st != proto::IoStatus::kOk) {
      fmt::print(stderr, "chil-proto send on {}: {} {}\n", t->describe(), proto::to_string(st), t->last_error());
      return 1;
    }
    if (gap_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(gap_ms));
  }
  return 0;
}

int cmd_dump(const std::string& bus, long count, double timeout_s) {
  auto t = proto::open_transport(bus);
  // Tell a waiting test that the socket is open and listening.
  fmt::print(stderr, "chil-proto dump: listening on {}\n", t->describe());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  long n = 0;
  while (!g_stop && (count <= 0 || n < count)) {
    if (timeout_s > 0 && std::chrono::steady_clock::now() > deadline) {
      fmt::print(stderr, "chil-proto dump: timeout after {} frames\n", n);
      return 3;
    }
    proto::TimedFrame tf;
    const auto st = t->receive(tf, std::chrono::milliseconds(100));
    if (st == proto::IoStatus::kTimeout) continue;
    if (st != proto::IoStatus::kOk) {
      fmt::print(stderr, "chil-proto dump on {}: {} {}\n", t->describe(), proto::to_string(st), t->last_error());
      return 1;
    }
    fmt::print("{}\n", proto::format_log_line({tf.timestamp_ns, t->channel(), tf.frame}));
    std::fflush(stdout);
    ++n;
  }
  return 0;
}

// Frame latency from send to receive: two endpoints on one bus, one frame at a time (the
// next is sent once the previous has arrived, so queueing does not add up), timed on the
// host's clock at the send call and at the receive return (user space to user space, what
// a controller sees), after a warm-up.
int cmd_latency(const std::string& bus, int count, int warmup) {
  auto tx = proto::open_transport(bus);
  auto rx = proto::open_transport(bus);
  rx->set_filters({{0x7FE, 0x7FF}});
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // a hub holds new clients' frames briefly
  std::vector<double> us;
  proto::CanFrame f;
  f.id = 0x7FE;
  f.dlc = 8;
  for (int i = 0; i < warmup + count && !g_stop; ++i) {
    f.data[0] = static_cast<uint8_t>(i);
    const auto t0 = std::chrono::steady_clock::now();
    if (tx->send(f) != proto::IoStatus::kOk) {
      fmt::print(stderr, "chil-proto latency: send on {}: {}\n", tx->describe(), tx->last_error());
      return 1;
    }
    for (;;) {
      proto::TimedFrame tf;
      const auto st = rx->receive(tf, std::chrono::seconds(1));
      if (st == proto::IoStatus::kTimeout) {
        fmt::print(stderr, "chil-proto latency: frame {} not received within 1 s on {}\n", i, rx->describe());
        return 3;
      }
      if (st != proto::IoStatus::kOk) {
        fmt::print(stderr, "chil-proto latency: receive on {}: {}\n", rx->describe(), rx->last_error());
        return 1;
      }
      if (tf.frame.id == 0x7FE && tf.frame.data[0] == f.data[0]) break;
    }
    // The sender's own copy (a hub sends every frame to every other client too, and a
    // client that never reads would be dropped as a flood).
    for (proto::TimedFrame junk; tx->receive(junk, std::chrono::nanoseconds(0)) == proto::IoStatus::kOk;) {
    }
    if (i >= warmup) us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  const proto::Spread s = proto::spread(us);
  fmt::print("latency on {}: {} frames, p50 {:.1f} us, p99 {:.1f} us, p99.9 {:.1f} us, max {:.1f} us\n", tx->describe(),
             us.size(), s.p50, s.p99, s.p999, s.max);
  return 0;
}

int cmd_hub(const std::string& bind, int port) {
  proto::socketcand::Hub hub(bind, static_cast<uint16_t>(port));
  fmt::print("socketcand hub listening on {}:{}\n", bind, hub.port());
  std::fflush(stdout);
  hub.run(g_stop);
  const auto s = hub.stats();
  fmt::print("socketcand hub: {} clients, {} frames in, {} out, {} protocol errors, {} clients dropped\n",
             s.clients_accepted, s.frames_in, s.frames_out, s.protocol_errors, s.clients_dropped);
  return 0;
}

int cmd_lcm_publish(const std::string& url, int count) {
  lcm::LCM lc(url);
  if (!lc.good()) {
    fmt::print(stderr, "chil-proto lcm-publish: cannot open LCM at '{}'\n", url);
    return 1;
  }
  for (int i = 0; i < count; ++i) {
    clutch_hil::plant_truth_t t{};
    t.utime = proto::realtime_now_ns() / 1000;
    t.sim_time_us = 1000 * i;
    t.sequence_index = i;
    t.onc_chamber_pa = 1.0e5 * i;
    t.onc_region = static_cast<int8_t>(1 + i % 4);
    t.t23_us = -1;
    t.t34_us = -1;
    lc.publish("PLANT_TRUTH", &t);
    clutch_hil::estimator_state_t e{};
    e.utime = t.utime;
    e.plant_time_us = t.sim_time_us;
    e.p_hat_pa = 2.0e5 * i;
    lc.publish("ESTIMATOR_STATE", &e);
    clutch_hil::shift_summary_t s{};
    s.utime = t.utime;
    s.shift_index = i;
    s.abort_reason = i % 2 ? "stale TCM_Speeds" : "";
    s.aborted = i % 2;
    s.e_t23_s = 0.001 * i;
    lc.publish("SHIFT_SUMMARY", &s);
    clutch_hil::adaptation_record_t a{};
    a.utime = t.utime;
    a.update_index = i;
    a.method = "kalman";
    a.jacobian[1][2] = 0.5 * i;
    lc.publish("ADAPTATION", &a);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"clutch-hil protocol tool: bus load, codec checks, frame send/dump, socketcand hub"};
  app.require_subcommand(1);
  long bitrate = proto::kBusBitrate_bps;
  auto* busload = app.add_subcommand("busload", "worst-case bus load of the DBC's frames");
  busload->add_option("--bitrate", bitrate, "bit/s")->check(CLI::PositiveNumber);
  int count = 3;
  unsigned seed = 1;
  auto* samples = app.add_subcommand("samples", "encode sample values of every message (JSON lines)");
  samples->add_option("--count", count)->check(CLI::PositiveNumber);
  samples->add_option("--seed", seed);
  std::string path = "-";
  auto* decode = app.add_subcommand("decode", "decode a can-utils log (JSON lines)");
  decode->add_option("file", path, "log file, or - for stdin");
  std::string bus;
  std::vector<std::string> frames;
  int gap_ms = 0;
  auto* send = app.add_subcommand("send", "send frames (ID#DATA) on a bus");
  send->add_option("--bus", bus, "vcan0 | can0 | socketcand://HOST:PORT/BUS")->required();
  send->add_option("--gap-ms", gap_ms, "pause between frames");
  send->add_option("frames", frames, "frames as ID#DATA")->required();
  long n = 0;
  double timeout_s = 0;
  auto* dump = app.add_subcommand("dump", "print received frames as a candump -L log");
  dump->add_option("--bus", bus, "vcan0 | can0 | socketcand://HOST:PORT/BUS")->required();
  dump->add_option("-n,--count", n, "stop after N frames (0: never)");
  dump->add_option("--timeout", timeout_s, "give up after this many seconds (exit 3)");
  int lat_count = 2000, lat_warmup = 100;
  auto* latency = app.add_subcommand("latency", "frame latency from send to receive on a bus (p50/p99/p99.9)");
  latency->add_option("--bus", bus, "vcan0 | can0 | socketcand://HOST:PORT/BUS")->required();
  latency->add_option("--count", lat_count, "frames timed")->check(CLI::Range(1, 10000000));
  latency->add_option("--warmup", lat_warmup, "frames sent first, not timed")->check(CLI::NonNegativeNumber);
  std::string bind = "127.0.0.1";
  int port = proto::socketcand::kDefaultPort;
  auto* hub = app.add_subcommand("hub", "socketcand hub that stands in for vcan");
  hub->add_option("--bind", bind, "IPv4 address to listen on");
  hub->add_option("--port", port, "TCP port (0: any free)")->check(CLI::Range(0, 65535));
  std::string url;
  auto* lcmpub = app.add_subcommand("lcm-publish", "publish sample trace messages");
  lcmpub->add_option("--url", url, "LCM URL, e.g. memq:// or udpm://239.255.76.67:7667?ttl=0")->required();
  lcmpub->add_option("--count", count)->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    if (*busload) return cmd_busload(bitrate);
    if (*samples) return cmd_samples(count, seed);
    if (*decode) return cmd_decode(path);
    if (*send) return cmd_send(bus, frames, gap_ms);
    if (*dump) return cmd_dump(bus, n, timeout_s);
    if (*hub) return cmd_hub(bind, port);
    if (*latency) return cmd_latency(bus, lat_count, lat_warmup);
    if (*lcmpub) return cmd_lcm_publish(url, count);
  } catch (const std::exception& e) {
    fmt::print(stderr, "chil-proto: {}\n", e.what());
    return 1;
  }
  return 2;
}
