// can-utils log format: what candump -L writes, canplayer and cantools decode read.
#include "clutch_hil/protocol/frame_log.hpp"

#include <gtest/gtest.h>

using namespace clutch_hil::protocol;

TEST(FrameLog, FormatsAsCandumpL) {
  LoggedFrame f{1'700'000'000'000'100'000, "vcan0", {}};
  f.frame.id = 0x123;
  f.frame.dlc = 4;
  f.frame.data = {0xDE, 0xAD, 0xBE, 0xEF};
  EXPECT_EQ(format_log_line(f), "(1700000000.000100) vcan0 123#DEADBEEF");
  f.frame.extended = true;
  f.frame.id = 0x1ABCDEF0;
  f.frame.dlc = 0;
  EXPECT_EQ(format_log_line(f), "(1700000000.000100) vcan0 1ABCDEF0#");
}

TEST(FrameLog, ParsesWhatItWrites) {
  std::string err;
  auto f = parse_log_line("(1700000000.000100) vcan0 123#DEADBEEF\n", err);
  ASSERT_TRUE(f) << err;
  EXPECT_EQ(f->timestamp_ns, 1'700'000'000'000'100'000);
  EXPECT_EQ(f->channel, "vcan0");
  EXPECT_EQ(f->frame.id, 0x123u);
  EXPECT_EQ(f->frame.dlc, 4);
  EXPECT_EQ(f->frame.data[3], 0xEF);
  EXPECT_EQ(format_log_line(*f), "(1700000000.000100) vcan0 123#DEADBEEF");
}

TEST(FrameLog, BadLinesSayWhatIsWrong) {
  std::string err;
  EXPECT_FALSE(parse_log_line("vcan0 123#00", err));
  EXPECT_NE(err.find("SECONDS"), std::string::npos);
  EXPECT_FALSE(parse_log_line("(1.0) vcan0 12#00", err));
  EXPECT_NE(err.find("3 (11-bit)"), std::string::npos);
  EXPECT_FALSE(parse_log_line("(1.0) vcan0 123#0", err));
  EXPECT_NE(err.find("two hex digits"), std::string::npos);
  EXPECT_FALSE(parse_log_line("(1.0) vcan0 123#GG", err));
  EXPECT_NE(err.find("bad hex"), std::string::npos);
  EXPECT_FALSE(parse_log_line("(1.0) vcan0 800#00", err));
  EXPECT_NE(err.find("bad CAN ID"), std::string::npos);
  EXPECT_FALSE(parse_log_line("(1.0) vcan0 123#001122334455667788", err));
  EXPECT_FALSE(parse_log_line("(1.0) vcan0", err));
  EXPECT_FALSE(parse_log_line("", err));
}
