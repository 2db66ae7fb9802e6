// E2E Profile 1 CRC and counter arithmetic against the reference vector of DESIGN.md.
#include "clutch_hil/protocol/e2e.hpp"

#include <gtest/gtest.h>

#include <array>

using namespace clutch_hil::protocol;

TEST(E2eP01, ReferenceVectorFromAutosarE2e) {
  // PyPI autosar-e2e, P01, data ID mode BOTH: data ID 0x1234, counter 1,
  // payload 11 22 33 44 55 66 -> c0 01 11 22 33 44 55 66.
  std::array<uint8_t, 8> frame{0x00, 0x01, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66};
  EXPECT_EQ(e2e_p01_crc(0x1234, frame), 0xC0);
}

TEST(E2eP01, Crc8SaeJ1850CheckValue) {
  // The catalogue check value of CRC-8/SAE-J1850 over "123456789" is 0x4B.
  const std::array<uint8_t, 9> msg{'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(crc8_sae_j1850(msg, 0, true), 0x4B);
}

TEST(E2eP01, CrcDependsOnDataIdAndEveryPayloadBit) {
  std::array<uint8_t, 8> frame{0x00, 0x05, 1, 2, 3, 4, 5, 6};
  const uint8_t base = e2e_p01_crc(0x1234, frame);
  EXPECT_NE(e2e_p01_crc(0x1235, frame), base);
  EXPECT_NE(e2e_p01_crc(0x1334, frame), base);
  for (size_t byte = 1; byte < frame.size(); ++byte)
    for (int bit = 0; bit < 8; ++bit) {
      auto f = frame;
      f[byte] ^= static_cast<uint8_t>(1u << bit);
      EXPECT_NE(e2e_p01_crc(0x1234, f), base) << "byte " << byte << " bit " << bit;
    }
  auto f = frame;
  f[0] ^= 0xFF;  // the CRC byte itself is not covered
  EXPECT_EQ(e2e_p01_crc(0x1234, f), base);
}

TEST(E2eP01, CounterDeltaWrapsAt15) {
  EXPECT_EQ(e2e_counter_delta(3, 4), 1);
  EXPECT_EQ(e2e_counter_delta(14, 0), 1);
  EXPECT_EQ(e2e_counter_delta(13, 1), 3);
  EXPECT_EQ(e2e_counter_delta(7, 7), 0);
}
