// In-memory bus: broadcast to every other endpoint, in order, with filters.
#include "clutch_hil/protocol/memory_bus.hpp"

#include <gtest/gtest.h>

#include <thread>

using namespace clutch_hil::protocol;
using namespace std::chrono_literals;

namespace {
CanFrame frame(uint32_t id, uint8_t b0) {
  CanFrame f;
  f.id = id;
  f.dlc = 1;
  f.data[0] = b0;
  return f;
}
}  // namespace

TEST(MemoryBus, BroadcastsToOthersNotToTheSender) {
  int64_t now = 42;
  auto bus = MemoryBus::create("mem0", [&] { return now; });
  auto a = bus->connect(), b = bus->connect(), c = bus->connect();
  ASSERT_EQ(a->send(frame(0x100, 1)), IoStatus::kOk);
  TimedFrame got;
  ASSERT_EQ(b->receive(got, 0ms), IoStatus::kOk);
  EXPECT_EQ(got.frame, frame(0x100, 1));
  EXPECT_EQ(got.timestamp_ns, 42);
  ASSERT_EQ(c->receive(got, 0ms), IoStatus::kOk);
  EXPECT_EQ(a->receive(got, 0ms), IoStatus::kTimeout);
  EXPECT_EQ(a->channel(), "mem0");
}

TEST(MemoryBus, KeepsOrderAndAppliesFilters) {
  auto bus = MemoryBus::create();
  auto tx = bus->connect(), rx = bus->connect();
  rx->set_filters({{0x110, 0x7FE}});  // 0x110 and 0x111 only
  for (uint8_t i = 0; i < 10; ++i) tx->send(frame(i % 2 ? 0x110 : 0x200, i));
  tx->send(frame(0x111, 99));
  TimedFrame got;
  for (uint8_t i = 1; i < 10; i += 2) {
    ASSERT_EQ(rx->receive(got, 0ms), IoStatus::kOk);
    EXPECT_EQ(got.frame.data[0], i);
  }
  ASSERT_EQ(rx->receive(got, 0ms), IoStatus::kOk);
  EXPECT_EQ(got.frame.id, 0x111u);
  EXPECT_EQ(rx->receive(got, 0ms), IoStatus::kTimeout);
}

TEST(MemoryBus, ReceiveWaitsForAFrameFromAnotherThread) {
  auto bus = MemoryBus::create();
  auto tx = bus->connect(), rx = bus->connect();
  std::thread t([&] {
    std::this_thread::sleep_for(20ms);
    tx->send(frame(0x123, 7));
  });
  TimedFrame got;
  EXPECT_EQ(rx->receive(got, 5s), IoStatus::kOk);
  EXPECT_EQ(got.frame.data[0], 7);
  t.join();
}

TEST(MemoryBus, AFullQueueDropsForThatReceiverOnly) {
  auto bus = MemoryBus::create();
  auto tx = bus->connect(), small = bus->connect(2), big = bus->connect();
  for (uint8_t i = 0; i < 5; ++i) tx->send(frame(0x1, i));
  TimedFrame got;
  int n_small = 0, n_big = 0;
  while (small->receive(got, 0ms) == IoStatus::kOk) ++n_small;
  while (big->receive(got, 0ms) == IoStatus::kOk) ++n_big;
  EXPECT_EQ(n_small, 2);
  EXPECT_EQ(n_big, 5);
}
