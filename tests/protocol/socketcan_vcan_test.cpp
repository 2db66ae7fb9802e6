// SocketCAN transport on a real vcan0, checked with can-utils (label `vcan`).
// Needs vcan0 up: scripts/test runs this label inside the VM of scripts/vm-run when the
// host kernel has no CAN; on a laptop with `modprobe vcan` it runs directly.
#include "clutch_hil/protocol/socketcan.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include "clutch_hil/protocol/frame_log.hpp"
#include "clutch_hil_messages.hpp"

using namespace clutch_hil::protocol;
using namespace std::chrono_literals;

namespace {
const char* kIf = "vcan0";

void require_vcan() {
  try {
    SocketCanTransport probe(kIf);
  } catch (const TransportError& e) {
    FAIL() << e.what() << "\n(run this label through scripts/test, or inside scripts/vm-run)";
  }
}
}  // namespace

TEST(SocketCanVcan, FramesSentByTheTransportAreSeenByCandump) {
  require_vcan();
  SocketCanTransport tx(kIf);
  FILE* dump = ::popen("timeout 10 candump -L -n 3 vcan0,110:7FF 2>&1", "r");
  ASSERT_NE(dump, nullptr);
  std::vector<CanFrame> sent;
  for (uint8_t i = 0; i < 3; ++i) {
    TcmSpeeds s;
    s.turbine_speed_rpm = 1500 + 10 * i;
    s.turbine_speed_valid = 1;
    CanFrame f;
    encode(s, i, f);
    sent.push_back(f);
  }
  // The burst again every 200 ms until candump has its three: it binds its socket some
  // time after popen returns (under load, in the VM, more than the 500 ms once slept here),
  // and a frame sent before that is not seen. It may so start mid-burst: the frames it
  // saw are then the burst's in cyclic order.
  std::atomic<bool> done{false};
  std::atomic<int> send_errors{0};
  std::thread sender([&] {
    while (!done) {
      for (const CanFrame& f : sent)
        if (tx.send(f) != IoStatus::kOk) ++send_errors;
      std::this_thread::sleep_for(200ms);
    }
  });
  std::vector<LoggedFrame> seen;
  char line[256];
  std::string all;
  while (std::fgets(line, sizeof line, dump)) {
    all += line;
    std::string err;
    if (auto lf = parse_log_line(line, err)) seen.push_back(*lf);
  }
  done = true;
  sender.join();
  EXPECT_EQ(send_errors, 0) << tx.last_error();
  EXPECT_EQ(::pclose(dump), 0) << all;
  ASSERT_EQ(seen.size(), 3u) << all;
  size_t k = 0;
  while (k < 3 && !(seen[0].frame == sent[k])) ++k;
  ASSERT_LT(k, 3u) << all;
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(seen[i].channel, "vcan0");
    EXPECT_EQ(seen[i].frame, sent[(k + i) % 3]) << all;
  }
}

TEST(SocketCanVcan, FramesFromCansendAreReceivedAndDecoded) {
  require_vcan();
  SocketCanTransport rx(kIf);
  rx.set_filters({{TcmTorqueObs::kId, 0x7FF}});
  TcmTorqueObs obs;
  obs.obs_valid = 1;
  obs.obs_quality = 6;
  obs.output_shaft_torque_nm = 842.6;
  obs.plant_sim_time_ms = 12.5;
  CanFrame f;
  encode(obs, 9, f);
  const int64_t before = realtime_now_ns();
  // Noise on another ID that the kernel filter must drop.
  ASSERT_EQ(std::system("cansend vcan0 123#DEADBEEF"), 0);
  ASSERT_EQ(std::system(("cansend vcan0 " + format_frame_text(f)).c_str()), 0);
  TimedFrame got;
  ASSERT_EQ(rx.receive(got, 3s), IoStatus::kOk) << rx.last_error();
  EXPECT_EQ(got.frame, f);
  EXPECT_EQ(got.source, TimestampSource::kKernel);
  EXPECT_GE(got.timestamp_ns, before);
  EXPECT_LE(got.timestamp_ns, realtime_now_ns());
  TcmTorqueObs back;
  uint8_t ctr = 0;
  ASSERT_EQ(decode(got.frame, back, ctr), DecodeError::kNone);
  EXPECT_EQ(ctr, 9);
  EXPECT_NEAR(back.output_shaft_torque_nm, 842.6, 0.1 + 1e-9);
  EXPECT_EQ(rx.receive(got, 100ms), IoStatus::kTimeout);  // 0x123 was filtered out
}

TEST(SocketCanVcan, TwoTransportsTalkAndTimeoutsAreReported) {
  require_vcan();
  SocketCanTransport a(kIf), b(kIf);
  TimedFrame got;
  EXPECT_EQ(b.receive(got, 50ms), IoStatus::kTimeout);
  CanFrame f;
  f.id = 0x18DAF110;
  f.extended = true;
  f.dlc = 3;
  f.data = {1, 2, 3};
  ASSERT_EQ(a.send(f), IoStatus::kOk);
  ASSERT_EQ(b.receive(got, 1s), IoStatus::kOk);
  EXPECT_EQ(got.frame, f);
  EXPECT_EQ(a.receive(got, 50ms), IoStatus::kTimeout);  // no loopback of own frames
}

TEST(SocketCanVcan, AMissingInterfaceIsNamed) {
  require_vcan();
  try {
    SocketCanTransport t("vcan9");
    FAIL();
  } catch (const TransportError& e) {
    EXPECT_NE(std::string(e.what()).find("'vcan9' does not exist"), std::string::npos) << e.what();
  }
}
