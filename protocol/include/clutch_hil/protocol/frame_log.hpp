// Frame logs in the can-utils text format, as `candump -L` writes and `canplayer` and
// `cantools decode` read:   (1700000000.000100) vcan0 123#DEADBEEF
// 29-bit IDs have 8 hex digits; remote frames ("123#R") are not used on this bus.
#pragma once
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>

#include "clutch_hil/protocol/transport.hpp"

namespace clutch_hil::protocol {

struct LoggedFrame {
  int64_t timestamp_ns = 0;
  std::string channel;
  CanFrame frame;
};

std::string format_log_line(const LoggedFrame& f);  // without the newline
// Parses one line; on failure returns nothing and sets `error` to what is wrong in it.
std::optional<LoggedFrame> parse_log_line(std::string_view line, std::string& error);
// The "123#DEADBEEF" part alone (as cansend takes it).
std::string format_frame_text(const CanFrame& f);
bool parse_frame_text(std::string_view text, CanFrame& out, std::string& error);

// Appends frames to a log file, flushed line by line so that a killed run keeps what it
// logged. Throws std::runtime_error naming the path when the file cannot be opened.
class FrameLogWriter {
 public:
  explicit FrameLogWriter(const std::string& path);
  ~FrameLogWriter();
  FrameLogWriter(const FrameLogWriter&) = delete;
  FrameLogWriter& operator=(const FrameLogWriter&) = delete;
  void write(const TimedFrame& f, std::string_view channel);

 private:
  std::FILE* file_ = nullptr;
};

}  // namespace clutch_hil::protocol
