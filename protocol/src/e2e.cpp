#include "clutch_hil/protocol/e2e.hpp"

#include <array>

namespace clutch_hil::protocol {
namespace {
// Table-driven CRC-8 (polynomial 0x1D). Written here because the Debian-packaged libraries
// offer no SAE J1850 CRC-8, and it is a dozen lines checked against the reference vector.
constexpr std::array<uint8_t, 256> make_table() {
  std::array<uint8_t, 256> t{};
  for (int i = 0; i < 256; ++i) {
    uint8_t c = static_cast<uint8_t>(i);
    for (int b = 0; b < 8; ++b) c = static_cast<uint8_t>((c & 0x80) ? (c << 1) ^ 0x1D : (c << 1));
    t[static_cast<size_t>(i)] = c;
  }
  return t;
}
constexpr auto kTable = make_table();
}  // namespace

uint8_t crc8_sae_j1850(std::span<const uint8_t> data, uint8_t start, bool first_call) {
  uint8_t crc = first_call ? uint8_t{0xFF} : static_cast<uint8_t>(start ^ 0xFF);
  for (uint8_t byte : data) crc = kTable[crc ^ byte];
  return static_cast<uint8_t>(crc ^ 0xFF);
}

uint8_t e2e_p01_crc(uint16_t data_id, std::span<const uint8_t> frame) {
  const uint8_t id_lo = static_cast<uint8_t>(data_id & 0xFF);
  const uint8_t id_hi = static_cast<uint8_t>(data_id >> 8);
  uint8_t crc = crc8_sae_j1850(std::span<const uint8_t>(&id_lo, 1), 0xFF, false);
  crc = crc8_sae_j1850(std::span<const uint8_t>(&id_hi, 1), crc, false);
  if (frame.size() > 1) crc = crc8_sae_j1850(frame.subspan(1), crc, false);
  return static_cast<uint8_t>(crc ^ 0xFF);
}

}  // namespace clutch_hil::protocol
