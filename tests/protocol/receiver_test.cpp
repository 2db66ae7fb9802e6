// Receiver validation: every rejection reason is counted, stale values are reported stale.
#include "clutch_hil/protocol/receiver.hpp"

#include <gtest/gtest.h>

#include "clutch_hil/protocol/e2e.hpp"
#include "clutch_hil_messages.hpp"

using namespace clutch_hil::protocol;

namespace {
constexpr int64_t kMs = 1'000'000;
CanFrame speeds(uint8_t counter, double turbine_rpm = 2000) {
  TcmSpeeds s;
  s.turbine_speed_rpm = turbine_rpm;
  s.turbine_speed_valid = 1;
  CanFrame f;
  encode(s, counter, f);
  return f;
}
}  // namespace

TEST(Receiver, AcceptsASequenceAndHandsOutFreshValues) {
  Receiver<TcmSpeeds> rx;
  EXPECT_FALSE(rx.latest(0).has_value());
  for (int i = 0; i < 20; ++i) EXPECT_EQ(rx.on_frame(speeds(static_cast<uint8_t>(i % 15), 1000 + i), i * 2 * kMs, i * 2 * kMs), DecodeError::kNone);
  auto s = rx.latest(40 * kMs);
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->fresh);
  EXPECT_NEAR(s->value.turbine_speed_rpm, 1019, 0.25);
  EXPECT_EQ(rx.counters().accepted, 20u);
  EXPECT_EQ(rx.counters().rejected_total(), 0u);
}

TEST(Receiver, ValueOlderThanTheTimeoutIsStale) {
  Receiver<TcmSpeeds> rx;
  rx.on_frame(speeds(0), 0, 0);
  EXPECT_TRUE(rx.latest(10 * kMs)->fresh);   // timeout of TCM_Speeds is 10 ms
  EXPECT_FALSE(rx.latest(11 * kMs)->fresh);
  EXPECT_EQ(rx.latest(11 * kMs)->age_ns, 11 * kMs);
}

TEST(Receiver, CountsEachRejectionReason) {
  Receiver<TcmSpeeds> rx;
  ASSERT_EQ(rx.on_frame(speeds(0), 0, 0), DecodeError::kNone);
  EXPECT_EQ(rx.on_frame(speeds(0), 2 * kMs, 2 * kMs), DecodeError::kRepeatedCounter);
  EXPECT_EQ(rx.on_frame(speeds(2), 4 * kMs, 4 * kMs), DecodeError::kNone);  // one lost: tolerated
  EXPECT_EQ(rx.counters().lost_frames, 1u);
  EXPECT_EQ(rx.on_frame(speeds(9), 6 * kMs, 6 * kMs), DecodeError::kCounterJump);
  EXPECT_EQ(rx.on_frame(speeds(10), 8 * kMs, 8 * kMs), DecodeError::kNone);  // resynchronised
  CanFrame bad = speeds(11);
  bad.data[3] ^= 1;
  EXPECT_EQ(rx.on_frame(bad, 10 * kMs, 10 * kMs), DecodeError::kBadCrc);
  bad = speeds(11);
  bad.dlc = 6;
  EXPECT_EQ(rx.on_frame(bad, 10 * kMs, 10 * kMs), DecodeError::kWrongDlc);
  bad = speeds(11);
  bad.id = TcmTorqueObs::kId;
  EXPECT_EQ(rx.on_frame(bad, 10 * kMs, 10 * kMs), DecodeError::kWrongId);
  // A frame that sat in a queue longer than the timeout is refused as stale.
  EXPECT_EQ(rx.on_frame(speeds(11), 10 * kMs, 25 * kMs), DecodeError::kStale);
  // Out of range: TCU_Status.ShiftPhase 8..15 is outside the DBC's [0, 7].
  Receiver<TcuStatus> st;
  TcuStatus s;
  CanFrame f;
  encode(s, 0, f);
  f.data[1] |= 0x80;
  f.data[0] = e2e_p01_crc(TcuStatus::kE2eDataId, f.payload());
  EXPECT_EQ(st.on_frame(f, 0, 0), DecodeError::kOutOfRange);
  EXPECT_EQ(st.counters().rejected_by(DecodeError::kOutOfRange), 1u);

  const RxCounters& c = rx.counters();
  EXPECT_EQ(c.rejected_by(DecodeError::kRepeatedCounter), 1u);
  EXPECT_EQ(c.rejected_by(DecodeError::kCounterJump), 1u);
  EXPECT_EQ(c.rejected_by(DecodeError::kBadCrc), 1u);
  EXPECT_EQ(c.rejected_by(DecodeError::kWrongDlc), 1u);
  EXPECT_EQ(c.rejected_by(DecodeError::kWrongId), 1u);
  EXPECT_EQ(c.rejected_by(DecodeError::kStale), 1u);
  EXPECT_EQ(c.rejected_total(), 6u);
  EXPECT_EQ(c.accepted, 3u);
  // Rejected frames never replace the value.
  EXPECT_NEAR(rx.latest(10 * kMs)->value.turbine_speed_rpm, 2000, 0.25);
}

TEST(Receiver, AfterASilenceAnyCounterStartsANewSequence) {
  Receiver<TcmSpeeds> rx;
  rx.on_frame(speeds(5), 0, 0);
  // The sender restarted (counter back to 0) after 100 ms of silence: not a jump.
  EXPECT_EQ(rx.on_frame(speeds(0), 100 * kMs, 100 * kMs), DecodeError::kNone);
}
