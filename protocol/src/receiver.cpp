#include "clutch_hil/protocol/receiver.hpp"

#include "clutch_hil/protocol/e2e.hpp"

namespace clutch_hil::protocol {

std::string_view to_string(DecodeError e) {
  switch (e) {
    case DecodeError::kNone: return "ok";
    case DecodeError::kWrongId: return "wrong_id";
    case DecodeError::kWrongDlc: return "wrong_dlc";
    case DecodeError::kBadCrc: return "bad_crc";
    case DecodeError::kBadCounter: return "bad_counter";
    case DecodeError::kRepeatedCounter: return "repeated_counter";
    case DecodeError::kCounterJump: return "counter_jump";
    case DecodeError::kOutOfRange: return "out_of_range";
    case DecodeError::kStale: return "stale";
  }
  return "unknown";
}

uint64_t RxCounters::rejected_total() const {
  uint64_t n = 0;
  for (size_t i = 1; i < rejected.size(); ++i) n += rejected[i];
  return n;
}

RxCounters& RxCounters::operator+=(const RxCounters& o) {
  accepted += o.accepted;
  lost_frames += o.lost_frames;
  for (size_t i = 0; i < rejected.size(); ++i) rejected[i] += o.rejected[i];
  return *this;
}

FrameValidator::FrameValidator(const MessageInfo& info)
    : info_(&info), timeout_ns_(int64_t{info.rx_timeout_ms} * 1'000'000) {}

DecodeError FrameValidator::check(uint8_t counter, int64_t rx_time_ns, int64_t now_ns) {
  if (now_ns - rx_time_ns > timeout_ns_) return DecodeError::kStale;
  // After a silence longer than the timeout the sender may have restarted: any counter
  // begins a new sequence (as E2E P01 re-initialises after a timeout).
  if (has_last_ && rx_time_ns - last_rx_ns_ > timeout_ns_) resync_ = true;
  if (!resync_) {
    const uint8_t delta = e2e_counter_delta(last_counter_, counter);
    if (delta == 0) return DecodeError::kRepeatedCounter;
    if (delta > info_->max_delta_counter) {
      // Too many frames lost: reject this one, and take the next in sequence after it.
      last_counter_ = counter;
      return DecodeError::kCounterJump;
    }
    counters_.lost_frames += delta - 1u;
  }
  resync_ = false;
  last_counter_ = counter;
  last_rx_ns_ = rx_time_ns;
  has_last_ = true;
  return DecodeError::kNone;
}

void FrameValidator::count(DecodeError e) {
  if (e == DecodeError::kNone) ++counters_.accepted;
  else ++counters_.rejected[static_cast<size_t>(e)];
}

}  // namespace clutch_hil::protocol
