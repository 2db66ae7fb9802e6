// LCM trace types: publish and subscribe on memq:// (no network), fingerprints checked by
// decoding through the generated types.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include "clutch_hil/adaptation_record_t.hpp"
#include "clutch_hil/plant_truth_t.hpp"
#include "clutch_hil/shift_summary_t.hpp"

namespace {
struct Sink {
  std::vector<clutch_hil::plant_truth_t> truth;
  std::vector<clutch_hil::shift_summary_t> shifts;
  std::vector<clutch_hil::adaptation_record_t> adapt;
  void on_truth(const lcm::ReceiveBuffer*, const std::string&, const clutch_hil::plant_truth_t* m) { truth.push_back(*m); }
  void on_shift(const lcm::ReceiveBuffer*, const std::string&, const clutch_hil::shift_summary_t* m) { shifts.push_back(*m); }
  void on_adapt(const lcm::ReceiveBuffer*, const std::string&, const clutch_hil::adaptation_record_t* m) { adapt.push_back(*m); }
};
}  // namespace

TEST(LcmMemq, TraceTypesRoundTrip) {
  lcm::LCM lc("memq://");
  ASSERT_TRUE(lc.good());
  Sink sink;
  lc.subscribe("PLANT_TRUTH", &Sink::on_truth, &sink);
  lc.subscribe("SHIFT_SUMMARY", &Sink::on_shift, &sink);
  lc.subscribe("ADAPTATION", &Sink::on_adapt, &sink);
  clutch_hil::plant_truth_t t{};
  t.utime = 123;
  t.onc_chamber_pa = 8.5e5;
  t.onc_region = 3;
  t.t23_us = 150000;
  clutch_hil::shift_summary_t s{};
  s.shift_index = 7;
  s.aborted = true;
  s.abort_reason = "stale TCM_TorqueObs";
  clutch_hil::adaptation_record_t a{};
  a.jacobian[1][2] = -0.25;
  a.active_bounds[0] = -1;
  a.method = "kalman";
  lc.publish("PLANT_TRUTH", &t);
  lc.publish("SHIFT_SUMMARY", &s);
  lc.publish("ADAPTATION", &a);
  for (int i = 0; i < 3; ++i) ASSERT_GT(lc.handleTimeout(1000), 0);
  ASSERT_EQ(sink.truth.size(), 1u);
  EXPECT_DOUBLE_EQ(sink.truth[0].onc_chamber_pa, 8.5e5);
  EXPECT_EQ(sink.truth[0].onc_region, 3);
  EXPECT_EQ(sink.truth[0].t23_us, 150000);
  ASSERT_EQ(sink.shifts.size(), 1u);
  EXPECT_EQ(sink.shifts[0].abort_reason, "stale TCM_TorqueObs");
  ASSERT_EQ(sink.adapt.size(), 1u);
  EXPECT_DOUBLE_EQ(sink.adapt[0].jacobian[1][2], -0.25);
  EXPECT_EQ(sink.adapt[0].method, "kalman");
}

TEST(LcmMemq, AMessageOfAnotherTypeIsRefusedByTheFingerprint) {
  clutch_hil::plant_truth_t t{};
  std::vector<uint8_t> buf(static_cast<size_t>(t.getEncodedSize()));
  t.encode(buf.data(), 0, static_cast<int>(buf.size()));
  clutch_hil::shift_summary_t s;
  EXPECT_LT(s.decode(buf.data(), 0, static_cast<int>(buf.size())), 0);
}
