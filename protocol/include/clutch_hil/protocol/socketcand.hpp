// socketcand (linux-can/socketcand, doc/protocol.md) over TCP, raw mode: the protocol that
// python-can, `cantools monitor -i socketcand` and Kayak speak.
//
//  - SocketcandClient: a Transport to a remote bus (or to the hub below).
//  - SocketcandHub: the server side, enough of it for a bench: '< hi >', '< open BUS >',
//    '< rawmode >', '< bcmmode >', '< send ID DLC BYTES >', '< echo >'. Each frame sent by
//    one client goes as '< frame ID SECS.USECS BYTES >' to every other raw-mode client of
//    the same bus: it stands in for vcan on hosts whose kernel has no CAN.
// Garbage on the socket earns '< error ... >' and, past a size limit, a closed connection;
// it never stops the hub.
#pragma once
#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "clutch_hil/protocol/transport.hpp"

namespace clutch_hil::protocol::socketcand {

inline constexpr uint16_t kDefaultPort = 29536;
inline constexpr size_t kMaxMessageBytes = 512;  // longer '< ... >' is garbage

// Splits a TCP byte stream into '< ... >' messages.
class StreamParser {
 public:
  void feed(std::string_view bytes) { buffer_.append(bytes); }
  // The next message body (between '<' and '>', trimmed), or nothing yet. Bytes outside
  // '< >' or an over-long message set `garbage` to a description and are dropped.
  std::optional<std::string> next(std::string& garbage);
  size_t buffered() const { return buffer_.size(); }

 private:
  std::string buffer_;
};

std::string format_send(const CanFrame& f);                 // "< send 123 2 11 22 >"
std::string format_frame(const CanFrame& f, int64_t ts_ns);  // "< frame 123 1.000000 1122 >"
// Parse the body of a send / frame message (without the angle brackets). On failure
// return false with `error` naming the bad field.
bool parse_send(std::string_view body, CanFrame& out, std::string& error);
bool parse_frame(std::string_view body, CanFrame& out, int64_t& ts_ns, std::string& error);

struct Url {
  std::string host;
  uint16_t port = kDefaultPort;
  std::string bus;
};
// "socketcand://HOST[:PORT]/BUS"; throws TransportError naming what is wrong.
Url parse_url(std::string_view url);

class Client final : public Transport {
 public:
  // Connects and performs the hi/open/rawmode handshake; throws TransportError on failure.
  Client(const Url& url, std::chrono::milliseconds handshake_timeout = std::chrono::milliseconds(3000));
  ~Client() override;
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  IoStatus send(const CanFrame& frame) override;
  IoStatus receive(TimedFrame& out, std::chrono::nanoseconds timeout) override;
  void set_filters(const std::vector<IdFilter>& filters) override { filters_ = filters; }
  std::string channel() const override { return url_.bus; }
  std::string describe() const override;
  uint64_t server_errors() const { return server_errors_; }

 private:
  bool read_some(int timeout_ms);
  std::string expect(std::chrono::milliseconds timeout);
  Url url_;
  int fd_ = -1;
  StreamParser parser_;
  std::vector<IdFilter> filters_;
  uint64_t server_errors_ = 0;
};

struct HubStats {
  uint64_t clients_accepted = 0;
  uint64_t frames_in = 0;
  uint64_t frames_out = 0;
  uint64_t protocol_errors = 0;
  uint64_t clients_dropped = 0;  // closed for garbage beyond the limit
};

class Hub {
 public:
  // Listens on bind_address:port (port 0: any free port; see port()). Throws
  // TransportError when it cannot listen.
  Hub(const std::string& bind_address, uint16_t port);
  ~Hub();
  Hub(const Hub&) = delete;
  Hub& operator=(const Hub&) = delete;
  uint16_t port() const { return port_; }
  // Serves clients until `stop` becomes true (checked at least every 50 ms).
  void run(const std::atomic<bool>& stop);
  HubStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  uint16_t port_ = 0;
};

}  // namespace clutch_hil::protocol::socketcand
