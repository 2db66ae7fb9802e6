// Plain types shared by the generated message codec, the receivers and the transports.
// A CanFrame is a classic CAN frame (11- or 29-bit ID, up to 8 data bytes); codecs are
// pure functions on it, and sockets live behind the Transport interface.
#pragma once
#include <array>
#include <cstdint>
#include <span>
#include <string_view>

namespace clutch_hil::protocol {

struct CanFrame {
  uint32_t id = 0;         // 11-bit, or 29-bit when extended
  uint8_t dlc = 0;         // 0..8 data bytes
  bool extended = false;
  std::array<uint8_t, 8> data{};
  std::span<const uint8_t> payload() const { return {data.data(), dlc}; }
  bool operator==(const CanFrame&) const = default;
};

// Why a frame was not accepted. Receivers count each kind.
enum class DecodeError : uint8_t {
  kNone = 0,
  kWrongId,           // not the message expected (or an extended ID)
  kWrongDlc,          // data length differs from the DBC
  kBadCrc,            // E2E CRC-8 mismatch
  kBadCounter,        // counter value 15 (invalid in E2E P01)
  kRepeatedCounter,   // same counter as the last frame: no new data
  kCounterJump,       // more frames lost than the message tolerates
  kOutOfRange,        // a signal's raw value outside its DBC range
  kStale,             // the frame was older than the message's timeout when processed
};
inline constexpr int kDecodeErrorCount = 9;
std::string_view to_string(DecodeError e);

// Result of encoding: which signals had to be saturated to their DBC range.
struct EncodeReport {
  uint32_t saturated_mask = 0;  // bit i: payload signal i (as in MessageInfo::signals)
  bool ok() const { return saturated_mask == 0; }
};

struct SignalInfo {
  const char* name;
  const char* unit;
  double scale, offset, minimum, maximum;
  uint8_t start_bit, length_bits;
  bool is_signed;
};

// Metadata of one DBC message (read from its attributes by the generator).
struct MessageInfo {
  const char* name;
  uint32_t id;
  uint8_t dlc;
  uint16_t cycle_time_ms;
  uint16_t e2e_data_id;
  uint8_t max_delta_counter;  // counter steps accepted without a resync (1 = no frame lost)
  uint16_t rx_timeout_ms;     // a value older than this is stale
  const char* sender;
  std::span<const SignalInfo> signals;  // payload signals, E2E CRC and counter excluded
};

}  // namespace clutch_hil::protocol
