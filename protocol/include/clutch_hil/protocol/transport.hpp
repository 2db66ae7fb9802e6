// One small interface for every way the bench reaches a CAN bus (after ros2_control's
// read/write hardware interface): send a frame, receive one with a timeout and a
// timestamp. Behind it: SocketCAN raw (vcan0, can0), a socketcand client (TCP, raw mode)
// for remote buses or hosts without CAN, and an in-memory bus for tests and in-process
// runs. Opening a transport that cannot work throws TransportError naming the cause (a
// start-up error); in the loop, send/receive return status values and never throw.
#pragma once
#include <chrono>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "clutch_hil/protocol/codec_types.hpp"

namespace clutch_hil::protocol {

enum class TimestampSource : uint8_t { kKernel, kUserSpace };

struct TimedFrame {
  CanFrame frame;
  int64_t timestamp_ns = 0;  // CLOCK_REALTIME, ns since the epoch
  TimestampSource source = TimestampSource::kUserSpace;
};

enum class IoStatus : uint8_t {
  kOk,
  kTimeout,   // nothing arrived within the timeout
  kBusy,      // the transmit queue is full; the frame was not sent
  kClosed,    // the peer or the bus went away
  kError,     // see last_error()
};
std::string_view to_string(IoStatus s);

// Accept-list entry as SocketCAN's struct can_filter: (received_id & mask) == (id & mask).
struct IdFilter {
  uint32_t id;
  uint32_t mask;
};

class TransportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Transport {
 public:
  virtual ~Transport() = default;
  virtual IoStatus send(const CanFrame& frame) = 0;
  // Waits up to `timeout` (zero: poll) for one frame.
  virtual IoStatus receive(TimedFrame& out, std::chrono::nanoseconds timeout) = 0;
  // Only frames matching one of the filters are received (empty: all). Applied in the
  // kernel for SocketCAN, in user space elsewhere.
  virtual void set_filters(const std::vector<IdFilter>& filters) = 0;
  // Interface name as it appears in can-utils logs (vcan0, can0, ...).
  virtual std::string channel() const = 0;
  virtual std::string describe() const = 0;
  virtual std::string last_error() const { return last_error_; }
  // Frames the transport knows were lost before they could be read (a receive queue that
  // overflowed while the process was descheduled); 0 where it cannot tell.
  virtual uint64_t dropped_frames() const { return 0; }
  // Now, on the clock of this transport's receive timestamps (CLOCK_REALTIME for real
  // buses; the owner's clock for the memory bus), for judging the age of frames.
  virtual int64_t now_ns() const;

 protected:
  std::string last_error_;
};

// Opens a transport from a user's spec:
//   "vcan0", "can0", "socketcan:NAME"      SocketCAN raw on interface NAME
//   "socketcand://HOST:PORT/BUS"           socketcand client in raw mode
// (the in-memory bus is made in code: MemoryBus::connect()).
std::unique_ptr<Transport> open_transport(std::string_view spec);

bool matches(const std::vector<IdFilter>& filters, const CanFrame& f);
int64_t realtime_now_ns();
inline int64_t Transport::now_ns() const { return realtime_now_ns(); }

}  // namespace clutch_hil::protocol
