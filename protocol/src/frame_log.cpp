#include "clutch_hil/protocol/frame_log.hpp"

#include <cerrno>
#include <charconv>
#include <cstring>
#include <stdexcept>

#include <fmt/format.h>

namespace clutch_hil::protocol {
namespace {
int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}
}  // namespace

std::string format_frame_text(const CanFrame& f) {
  std::string s = f.extended ? fmt::format("{:08X}#", f.id) : fmt::format("{:03X}#", f.id);
  for (size_t i = 0; i < f.dlc; ++i) s += fmt::format("{:02X}", f.data[i]);
  return s;
}

bool parse_frame_text(std::string_view text, CanFrame& out, std::string& error) {
  const size_t hash = text.find('#');
  if (hash == std::string_view::npos) {
    error = fmt::format("frame '{}' has no '#'", text);
    return false;
  }
  CanFrame f{};
  const std::string_view id = text.substr(0, hash);
  if (id.size() != 3 && id.size() != 8) {
    error = fmt::format("CAN ID '{}' must have 3 (11-bit) or 8 (29-bit) hex digits", id);
    return false;
  }
  auto [p, ec] = std::from_chars(id.data(), id.data() + id.size(), f.id, 16);
  f.extended = id.size() == 8;
  if (ec != std::errc() || p != id.data() + id.size() || f.id > (f.extended ? 0x1FFFFFFFu : 0x7FFu)) {
    error = fmt::format("bad CAN ID '{}'", id);
    return false;
  }
  std::string_view data = text.substr(hash + 1);
  if (!data.empty() && (data[0] == 'R' || data[0] == '#')) {
    error = "remote and CAN FD frames are not supported";
    return false;
  }
  if (data.size() % 2 != 0 || data.size() > 16) {
    error = fmt::format("frame data '{}' must be 0..8 bytes of two hex digits", data);
    return false;
  }
  f.dlc = static_cast<uint8_t>(data.size() / 2);
  for (size_t i = 0; i < f.dlc; ++i) {
    const int hi = hex_digit(data[2 * i]), lo = hex_digit(data[2 * i + 1]);
    if (hi < 0 || lo < 0) {
      error = fmt::format("bad hex in frame data '{}'", data);
      return false;
    }
    f.data[i] = static_cast<uint8_t>(hi * 16 + lo);
  }
  out = f;
  return true;
}

std::string format_log_line(const LoggedFrame& f) {
  return fmt::format("({}.{:06d}) {} {}", f.timestamp_ns / 1'000'000'000, (f.timestamp_ns % 1'000'000'000) / 1000,
                     f.channel, format_frame_text(f.frame));
}

std::optional<LoggedFrame> parse_log_line(std::string_view line, std::string& error) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r' || line.back() == ' ')) line.remove_suffix(1);
  if (line.size() < 4 || line[0] != '(') {
    error = "line does not start with '(SECONDS.MICROS)'";
    return std::nullopt;
  }
  const size_t close = line.find(')');
  const size_t dot = line.find('.');
  if (close == std::string_view::npos || dot == std::string_view::npos || dot > close) {
    error = "bad timestamp: expected '(SECONDS.MICROS)'";
    return std::nullopt;
  }
  int64_t sec = 0, frac = 0;
  const std::string_view fs = line.substr(dot + 1, close - dot - 1);
  if (std::from_chars(line.data() + 1, line.data() + dot, sec).ec != std::errc() || fs.empty() || fs.size() > 9 ||
      std::from_chars(fs.data(), fs.data() + fs.size(), frac).ec != std::errc()) {
    error = fmt::format("bad timestamp '{}'", line.substr(0, close + 1));
    return std::nullopt;
  }
  for (size_t i = fs.size(); i < 9; ++i) frac *= 10;
  std::string_view rest = line.substr(close + 1);
  const size_t b = rest.find_first_not_of(' ');
  const size_t sp = rest.find(' ', b);
  if (b == std::string_view::npos || sp == std::string_view::npos) {
    error = "expected '(TIME) CHANNEL ID#DATA'";
    return std::nullopt;
  }
  LoggedFrame out;
  out.timestamp_ns = sec * 1'000'000'000 + frac;
  out.channel = std::string(rest.substr(b, sp - b));
  std::string_view ft = rest.substr(sp + 1);
  // candump -L may append " R" / " T" (direction) after the frame; take the first word.
  ft = ft.substr(0, ft.find(' '));
  if (!parse_frame_text(ft, out.frame, error)) return std::nullopt;
  return out;
}

FrameLogWriter::FrameLogWriter(const std::string& path) {
  file_ = std::fopen(path.c_str(), "a");
  if (!file_) throw std::runtime_error(fmt::format("cannot open frame log '{}': {}", path, std::strerror(errno)));
}

FrameLogWriter::~FrameLogWriter() {
  if (file_) std::fclose(file_);
}

void FrameLogWriter::write(const TimedFrame& f, std::string_view channel) {
  const std::string line = format_log_line({f.timestamp_ns, std::string(channel), f.frame});
  std::fprintf(file_, "%s\n", line.c_str());
  std::fflush(file_);
}

}  // namespace clutch_hil::protocol
