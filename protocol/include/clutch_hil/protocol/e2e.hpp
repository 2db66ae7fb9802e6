// AUTOSAR E2E Profile 1 protection, data ID mode BOTH (the mode used on this bus).
//
// CRC-8 SAE J1850: polynomial 0x1D, initial value 0xFF, final XOR 0xFF, as the AUTOSAR CRC
// library's Crc_CalculateCRC8. Profile 1 chains it (start 0xFF, not a first call) over the
// low then the high byte of the 16-bit data ID, then over the frame's bytes except the
// CRC byte (byte 0 here), and XORs the result with 0xFF.
// Counter: 4 bits, 0..14, in the low nibble of byte 1; 15 is invalid.
// Reference vector (PyPI autosar-e2e, P01, mode BOTH): data ID 0x1234, counter 1,
// payload 11 22 33 44 55 66 -> frame c0 01 11 22 33 44 55 66 (tests/protocol).
#pragma once
#include <cstdint>
#include <span>

namespace clutch_hil::protocol {

// Crc_CalculateCRC8 semantics: a first call starts from 0xFF; a later call continues from
// the previous call's result `start` (undoing its final XOR). Returns with final XOR 0xFF.
uint8_t crc8_sae_j1850(std::span<const uint8_t> data, uint8_t start, bool first_call);

// E2E P01 CRC of a frame whose CRC sits in byte 0: over the data ID and frame[1..].
uint8_t e2e_p01_crc(uint16_t data_id, std::span<const uint8_t> frame);

// Counter steps from `previous` to `current` in 0..14 arithmetic (0 = repeated).
inline uint8_t e2e_counter_delta(uint8_t previous, uint8_t current) {
  return static_cast<uint8_t>((current + 15u - previous) % 15u);
}

}  // namespace clutch_hil::protocol
