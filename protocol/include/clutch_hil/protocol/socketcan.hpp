// SocketCAN raw transport: one CAN_RAW socket bound to a named interface, non-blocking,
// with kernel receive timestamps (SO_TIMESTAMPNS) and kernel-side ID filters.
#pragma once
#include "clutch_hil/protocol/transport.hpp"

namespace clutch_hil::protocol {

class SocketCanTransport final : public Transport {
 public:
  // Throws TransportError when the kernel has no CAN or the interface does not exist.
  explicit SocketCanTransport(std::string interface_name);
  ~SocketCanTransport() override;
  SocketCanTransport(const SocketCanTransport&) = delete;
  SocketCanTransport& operator=(const SocketCanTransport&) = delete;

  IoStatus send(const CanFrame& frame) override;
  IoStatus receive(TimedFrame& out, std::chrono::nanoseconds timeout) override;
  void set_filters(const std::vector<IdFilter>& filters) override;
  std::string channel() const override { return ifname_; }
  std::string describe() const override { return "socketcan:" + ifname_; }
  int fd() const { return fd_; }
  // The kernel's count of frames dropped on this socket's full receive queue (SO_RXQ_OVFL).
  uint64_t dropped_frames() const override { return dropped_; }

 private:
  std::string ifname_;
  int fd_ = -1;
  uint64_t dropped_ = 0;
};

}  // namespace clutch_hil::protocol
