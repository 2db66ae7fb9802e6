#include "clutch_hil/protocol/socketcan.hpp"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace clutch_hil::protocol {
namespace {
std::string errno_text() { return std::strerror(errno); }
}  // namespace

SocketCanTransport::SocketCanTransport(std::string interface_name) : ifname_(std::move(interface_name)) {
  if (ifname_.empty() || ifname_.size() >= IFNAMSIZ)
    throw TransportError("SocketCAN: bad interface name '" + ifname_ + "'");
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0)
    throw TransportError("SocketCAN: cannot open a CAN_RAW socket (" + errno_text() +
                         "); this kernel has no CAN support: use the VM (scripts/vm-run) or a "
                         "socketcand:// bus");
  const unsigned index = if_nametoindex(ifname_.c_str());
  if (index == 0) {
    ::close(fd_);
    fd_ = -1;
    throw TransportError("SocketCAN: CAN interface '" + ifname_ + "' does not exist (for a virtual bus: "
                         "ip link add dev " + ifname_ + " type vcan && ip link set up " + ifname_ + ")");
  }
  const int on = 1;
  ::setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on);
  ::setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on);
  // A deep receive queue (the default holds a few hundred frames, under 0.1 s of this bus):
  // a descheduled reader, or a log replayed faster than it was recorded, must not lose
  // frames. SO_RCVBUFFORCE passes rmem_max when privileged; otherwise as much as allowed.
  const int rcvbuf = 4 << 20;
  if (::setsockopt(fd_, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0)
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
    const std::string why = errno_text();
    ::close(fd_);
    fd_ = -1;
    throw TransportError("SocketCAN: cannot bind to '" + ifname_ + "': " + why);
  }
}

SocketCanTransport::~SocketCanTransport() {
  if (fd_ >= 0) ::close(fd_);
}

IoStatus SocketCanTransport::send(const CanFrame& frame) {
  can_frame f{};
  f.can_id = frame.extended ? ((frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (frame.id & CAN_SFF_MASK);
  f.len = frame.dlc > 8 ? 8 : frame.dlc;
  std::memcpy(f.data, frame.data.data(), f.len);
  const ssize_t n = ::write(fd_, &f, sizeof f);
  if (n == static_cast<ssize_t>(sizeof f)) return IoStatus::kOk;
  if (n < 0 && (errno == EAGAIN || errno == ENOBUFS)) return IoStatus::kBusy;
  last_error_ = "SocketCAN write on " + ifname_ + ": " + (n < 0 ? errno_text() : "short write");
  return (n < 0 && errno == ENETDOWN) ? IoStatus::kClosed : IoStatus::kError;
}

IoStatus SocketCanTransport::receive(TimedFrame& out, std::chrono::nanoseconds timeout) {
  for (;;) {
    can_frame f{};
    iovec iov{&f, sizeof f};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(uint32_t))];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_, &msg, 0);
    if (n == static_cast<ssize_t>(sizeof f)) {
      if (f.can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG)) continue;  // error and remote frames carry no data for us
      out.frame = CanFrame{};
      out.frame.extended = (f.can_id & CAN_EFF_FLAG) != 0;
      out.frame.id = f.can_id & (out.frame.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
      out.frame.dlc = f.len > 8 ? 8 : f.len;
      std::memcpy(out.frame.data.data(), f.data, out.frame.dlc);
      out.source = TimestampSource::kUserSpace;
      out.timestamp_ns = realtime_now_ns();
      for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
          timespec ts;
          std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
          out.timestamp_ns = int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
          out.source = TimestampSource::kKernel;
        } else if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
          uint32_t drops;
          std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
          dropped_ = drops;  // cumulative since the socket was opened
        }
      }
      return IoStatus::kOk;
    }
    if (n >= 0) {
      last_error_ = "SocketCAN read on " + ifname_ + ": unexpected size " + std::to_string(n);
      return IoStatus::kError;
    }
    if (errno == EINTR) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK) {
      last_error_ = "SocketCAN read on " + ifname_ + ": " + errno_text();
      return errno == ENETDOWN ? IoStatus::kClosed : IoStatus::kError;
    }
    if (timeout.count() <= 0) return IoStatus::kTimeout;
    pollfd p{fd_, POLLIN, 0};
    const int ms = static_cast<int>((timeout.count() + 999'999) / 1'000'000);
    const int r = ::poll(&p, 1, ms);
    if (r == 0) return IoStatus::kTimeout;
    if (r < 0 && errno != EINTR) {
      last_error_ = "SocketCAN poll on " + ifname_ + ": " + errno_text();
      return IoStatus::kError;
    }
    timeout = std::chrono::nanoseconds(0);  // one wait only; then a last non-blocking read
    if (r > 0) continue;
    return IoStatus::kTimeout;
  }
}

void SocketCanTransport::set_filters(const std::vector<IdFilter>& filters) {
  std::vector<can_filter> k;
  for (const auto& f : filters) k.push_back({f.id, f.mask});
  // An empty list means "everything": the kernel default of one all-pass filter.
  if (k.empty()) k.push_back({0, 0});
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, k.data(), static_cast<socklen_t>(k.size() * sizeof(can_filter))) < 0)
    throw TransportError("SocketCAN: cannot set filters on " + ifname_ + ": " + errno_text());
}

}  // namespace clutch_hil::protocol
