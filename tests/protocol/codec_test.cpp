// Round trips of every DBC message through the generated codec, saturation reports and
// each decode rejection.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "clutch_hil/protocol/e2e.hpp"
#include "clutch_hil_messages.hpp"

using namespace clutch_hil::protocol;

namespace {
double lsb(const SignalInfo& s) { return s.scale; }
}  // namespace

TEST(Codec, EveryMessageRoundTripsWithinHalfAnLsb) {
  std::mt19937 rng(7);
  ASSERT_EQ(all_messages().size(), 6u);
  for (const MessageInfo* m : all_messages()) {
    for (int trial = 0; trial < 200; ++trial) {
      std::vector<double> v;
      for (const auto& s : m->signals) {
        double x = std::uniform_real_distribution<double>(s.minimum, s.maximum)(rng);
        if (trial == 0) x = s.minimum;
        if (trial == 1) x = s.maximum;
        if (s.scale == 1.0) x = std::round(x);
        v.push_back(x);
      }
      CanFrame f;
      EncodeReport rep;
      ASSERT_TRUE(encode_any(m->id, v, static_cast<uint8_t>(trial), f, rep)) << m->name;
      EXPECT_TRUE(rep.ok()) << m->name;
      EXPECT_EQ(f.id, m->id);
      EXPECT_EQ(f.dlc, m->dlc);
      std::vector<double> back;
      uint8_t ctr = 99;
      ASSERT_EQ(decode_any(f, back, ctr), DecodeError::kNone) << m->name;
      EXPECT_EQ(ctr, trial % 15);
      for (size_t i = 0; i < v.size(); ++i)
        EXPECT_LE(std::abs(back[i] - v[i]), 0.5 * lsb(m->signals[i]) + 1e-9) << m->name << "." << m->signals[i].name;
    }
  }
}

TEST(Codec, TypedStructCarriesPhysicalUnits) {
  TcuVfsCmd cmd;
  cmd.onc_pressure_cmd_kpa = 812.37;
  cmd.ofg_pressure_cmd_kpa = 1500.0;
  cmd.plant_time_echo_ms = 1234.56;
  CanFrame f;
  ASSERT_TRUE(encode(cmd, 4, f).ok());
  TcuVfsCmd back;
  uint8_t ctr = 0;
  ASSERT_EQ(decode(f, back, ctr), DecodeError::kNone);
  EXPECT_NEAR(back.onc_pressure_cmd_kpa, 812.35, 1e-9);  // 0.05 kPa resolution, rounded
  EXPECT_DOUBLE_EQ(back.ofg_pressure_cmd_kpa, 1500.0);
  EXPECT_NEAR(back.plant_time_echo_ms, 1234.56, 1e-9);
  EXPECT_EQ(ctr, 4);
  EXPECT_EQ(f.data[1] & 0x0F, 4);                       // counter in the low nibble of byte 1
  EXPECT_EQ(f.data[0], e2e_p01_crc(TcuVfsCmd::kE2eDataId, f.payload()));
}

TEST(Codec, OutOfRangeValuesSaturateAndAreReported) {
  TcuVfsCmd cmd;
  cmd.onc_pressure_cmd_kpa = 5000.0;  // above 3000
  cmd.ofg_pressure_cmd_kpa = -20.0;   // below 0
  CanFrame f;
  const EncodeReport rep = encode(cmd, 0, f);
  EXPECT_EQ(rep.saturated_mask, 0b011u);
  TcuVfsCmd back;
  uint8_t ctr;
  ASSERT_EQ(decode(f, back, ctr), DecodeError::kNone);
  EXPECT_DOUBLE_EQ(back.onc_pressure_cmd_kpa, 3000.0);
  EXPECT_DOUBLE_EQ(back.ofg_pressure_cmd_kpa, 0.0);
  cmd = {};
  cmd.onc_pressure_cmd_kpa = std::nan("");
  EXPECT_EQ(encode(cmd, 0, f).saturated_mask, 0b001u);  // NaN is never sent as a number
}

TEST(Codec, SignedSignalsKeepTheirSign) {
  TcmTorqueObs obs;
  obs.output_shaft_torque_nm = -1234.4;
  obs.obs_valid = 1;
  obs.obs_quality = 5;
  obs.plant_sim_time_ms = 987654.32;
  CanFrame f;
  ASSERT_TRUE(encode(obs, 14, f).ok());
  TcmTorqueObs back;
  uint8_t ctr;
  ASSERT_EQ(decode(f, back, ctr), DecodeError::kNone);
  EXPECT_NEAR(back.output_shaft_torque_nm, -1234.4, 0.1 + 1e-9);
  EXPECT_EQ(back.obs_quality, 5u);
  EXPECT_NEAR(back.plant_sim_time_ms, 987654.32, 1e-6);
}

TEST(Codec, DecodeRejectsWrongIdDlcCrcCounterAndRange) {
  PlantStatus st;
  st.oil_temperature_degc = 80;
  st.line_pressure_kpa = 1200;
  st.gear_engaged = 1;
  CanFrame good;
  ASSERT_TRUE(encode(st, 3, good).ok());
  PlantStatus out;
  uint8_t ctr;

  CanFrame f = good;
  f.id = 0x3A1;
  EXPECT_EQ(decode(f, out, ctr), DecodeError::kWrongId);
  f = good;
  f.extended = true;
  EXPECT_EQ(decode(f, out, ctr), DecodeError::kWrongId);
  f = good;
  f.dlc = 7;
  EXPECT_EQ(decode(f, out, ctr), DecodeError::kWrongDlc);
  f = good;
  f.data[4] ^= 0x10;
  EXPECT_EQ(decode(f, out, ctr), DecodeError::kBadCrc);
  f = good;
  f.data[1] = static_cast<uint8_t>((f.data[1] & 0xF0) | 0x0F);  // counter 15 is invalid
  f.data[0] = e2e_p01_crc(PlantStatus::kE2eDataId, f.payload());
  EXPECT_EQ(decode(f, out, ctr), DecodeError::kBadCounter);
  f = good;
  f.data[1] = static_cast<uint8_t>((f.data[1] & 0x0F) | 0xF0);  // GearEngaged 15: in range
  f.data[0] = e2e_p01_crc(PlantStatus::kE2eDataId, f.payload());
  EXPECT_EQ(decode(f, out, ctr), DecodeError::kNone);
  f = good;
  f.data[6] |= 0x60;  // PlantMode 3: outside [0, 2]
  f.data[0] = e2e_p01_crc(PlantStatus::kE2eDataId, f.payload());
  EXPECT_EQ(decode(f, out, ctr), DecodeError::kOutOfRange);
}

TEST(Codec, MetadataComesFromTheDbcAttributes) {
  EXPECT_EQ(TcuVfsCmd::kCycleTime_ms, 2);
  EXPECT_EQ(TcmTorqueObs::info().rx_timeout_ms, 10);
  EXPECT_STREQ(find_message(0x3A0)->name, "PLANT_Status");
  EXPECT_EQ(find_message(0x7FF), nullptr);
  // Data IDs must differ, or a frame could masquerade as another.
  for (const auto* a : all_messages())
    for (const auto* b : all_messages()) {
      if (a != b) { EXPECT_NE(a->e2e_data_id, b->e2e_data_id); }
    }
}
