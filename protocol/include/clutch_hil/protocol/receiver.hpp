// Receiver-side validation of one message: decode (ID, DLC, CRC, ranges), then the E2E
// counter sequence and frame age, counting every rejected frame by reason. The value of
// the last accepted frame is handed out only with its age and a fresh/stale verdict, so
// the user of a value can never mistake an old one for a current one.
//
// Pure logic: times are passed in (ns on one clock of the caller's choice), never read.
#pragma once
#include <array>
#include <cstdint>
#include <optional>

#include "clutch_hil/protocol/codec_types.hpp"

namespace clutch_hil::protocol {

struct RxCounters {
  uint64_t accepted = 0;
  uint64_t lost_frames = 0;  // frames skipped within the counter tolerance
  std::array<uint64_t, kDecodeErrorCount> rejected{};  // indexed by DecodeError
  uint64_t rejected_total() const;
  uint64_t rejected_by(DecodeError e) const { return rejected[static_cast<size_t>(e)]; }
  RxCounters& operator+=(const RxCounters& o);
};

// The message-independent part: counter sequence, frame age, counting.
class FrameValidator {
 public:
  explicit FrameValidator(const MessageInfo& info);
  // Judges a frame that decoded cleanly with alive counter `counter`.
  DecodeError check(uint8_t counter, int64_t rx_time_ns, int64_t now_ns);
  void count(DecodeError e);
  bool has_value() const { return has_last_; }
  int64_t last_rx_ns() const { return last_rx_ns_; }
  int64_t timeout_ns() const { return timeout_ns_; }
  const MessageInfo& info() const { return *info_; }
  const RxCounters& counters() const { return counters_; }

 private:
  const MessageInfo* info_;
  int64_t timeout_ns_;
  bool has_last_ = false;
  bool resync_ = true;  // the next counter starts a new sequence
  uint8_t last_counter_ = 0;
  int64_t last_rx_ns_ = 0;
  RxCounters counters_;
};

template <typename M>
struct Sample {
  M value;
  int64_t rx_time_ns;
  int64_t age_ns;
  bool fresh;  // age within the message's receive timeout
};

template <typename M>
class Receiver {
 public:
  Receiver() : validator_(M::info()) {}
  // One frame with the ID of M, its receive timestamp and the processing time.
  DecodeError on_frame(const CanFrame& frame, int64_t rx_time_ns, int64_t now_ns) {
    M decoded{};
    uint8_t counter = 0;
    DecodeError e = decode(frame, decoded, counter);
    if (e == DecodeError::kNone) e = validator_.check(counter, rx_time_ns, now_ns);
    validator_.count(e);
    if (e == DecodeError::kNone) value_ = decoded;
    return e;
  }
  // The last accepted value with its age, or nothing if no frame was ever accepted.
  std::optional<Sample<M>> latest(int64_t now_ns) const {
    if (!validator_.has_value()) return std::nullopt;
    const int64_t age = now_ns - validator_.last_rx_ns();
    return Sample<M>{value_, validator_.last_rx_ns(), age, age <= validator_.timeout_ns()};
  }
  bool fresh(int64_t now_ns) const {
    auto s = latest(now_ns);
    return s && s->fresh;
  }
  const RxCounters& counters() const { return validator_.counters(); }

 private:
  FrameValidator validator_;
  M value_{};
};

}  // namespace clutch_hil::protocol
