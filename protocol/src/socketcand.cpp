#include "clutch_hil/protocol/socketcand.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <map>
#include <mutex>
#include <sstream>
#include <vector>

#include <fmt/format.h>

namespace clutch_hil::protocol::socketcand {
namespace {

std::vector<std::string_view> split_ws(std::string_view s) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && s[i] == ' ') ++i;
    size_t j = i;
    while (j < s.size() && s[j] != ' ') ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_hex(std::string_view s, uint32_t& v) {
  if (s.empty() || s.size() > 8) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v, 16);
  return ec == std::errc() && p == s.data() + s.size();
}

bool parse_id(std::string_view tok, CanFrame& f, std::string& error) {
  uint32_t id = 0;
  if (!parse_hex(tok, id)) {
    error = fmt::format("bad CAN ID '{}'", tok);
    return false;
  }
  // socketcand's convention: 3 hex digits is an 11-bit ID, 8 digits a 29-bit one.
  f.extended = tok.size() > 3;
  if ((!f.extended && id > 0x7FF) || id > 0x1FFFFFFF) {
    error = fmt::format("CAN ID '{}' out of range", tok);
    return false;
  }
  f.id = id;
  return true;
}

bool parse_bytes(const std::vector<std::string_view>& toks, size_t from, CanFrame& f, std::string& error) {
  // Bytes come one per token ("11 22", also unpadded "1 f2" as python-can writes them)
  // or run together ("1122", as socketcand writes frames).
  std::string hex;
  for (size_t i = from; i < toks.size(); ++i) {
    if (toks[i].size() == 1) hex += '0';
    hex += toks[i];
  }
  if (hex.size() % 2 != 0 || hex.size() > 16) {
    error = fmt::format("bad data '{}'", hex);
    return false;
  }
  f.dlc = static_cast<uint8_t>(hex.size() / 2);
  for (size_t i = 0; i < f.dlc; ++i) {
    uint32_t b = 0;
    if (!parse_hex(std::string_view(hex).substr(2 * i, 2), b)) {
      error = fmt::format("bad data byte '{}'", hex.substr(2 * i, 2));
      return false;
    }
    f.data[i] = static_cast<uint8_t>(b);
  }
  return true;
}

std::string id_text(const CanFrame& f) { return f.extended ? fmt::format("{:08X}", f.id) : fmt::format("{:03X}", f.id); }

int64_t mono_ms() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1000 + ts.tv_nsec / 1'000'000;
}

bool write_all(int fd, std::string_view s) {
  while (!s.empty()) {
    const ssize_t n = ::send(fd, s.data(), s.size(), MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN) {
        pollfd p{fd, POLLOUT, 0};
        if (::poll(&p, 1, 100) <= 0) return false;
        continue;
      }
      return false;
    }
    s.remove_prefix(static_cast<size_t>(n));
  }
  return true;
}

}  // namespace

std::optional<std::string> StreamParser::next(std::string& garbage) {
  garbage.clear();
  auto has_text = [](std::string_view v) { return v.find_first_not_of(" \r\n\t") != std::string_view::npos; };
  const size_t close = buffer_.find('>');
  if (close == std::string::npos) {
    const size_t open = buffer_.find('<');
    const size_t junk = open == std::string::npos ? buffer_.size() : open;
    if (has_text(std::string_view(buffer_).substr(0, junk))) garbage = fmt::format("{} bytes outside '< >'", junk);
    buffer_.erase(0, junk);
    if (buffer_.size() > kMaxMessageBytes) {
      garbage = fmt::format("message longer than {} bytes", kMaxMessageBytes);
      buffer_.clear();
    }
    return std::nullopt;
  }
  // The message is the last '<' before the first '>'; whatever precedes it is garbage.
  const size_t open = buffer_.rfind('<', close);
  if (open == std::string::npos) {
    garbage = fmt::format("'>' without '<' after {} bytes", close);
    buffer_.erase(0, close + 1);
    return std::nullopt;
  }
  if (has_text(std::string_view(buffer_).substr(0, open))) garbage = fmt::format("{} bytes outside '< >'", open);
  std::string body = buffer_.substr(open + 1, close - open - 1);
  buffer_.erase(0, close + 1);
  if (body.size() > kMaxMessageBytes) {
    garbage = fmt::format("message longer than {} bytes", kMaxMessageBytes);
    return std::nullopt;
  }
  const size_t b = body.find_first_not_of(' ');
  const size_t e = body.find_last_not_of(' ');
  return b == std::string::npos ? std::string() : body.substr(b, e - b + 1);
}

std::string format_send(const CanFrame& f) {
  std::string s = fmt::format("< send {} {}", id_text(f), f.dlc);
  for (size_t i = 0; i < f.dlc; ++i) s += fmt::format(" {:02X}", f.data[i]);
  return s + " >";
}

std::string format_frame(const CanFrame& f, int64_t ts_ns) {
  std::string s = fmt::format("< frame {} {}.{:06d} ", id_text(f), ts_ns / 1'000'000'000, (ts_ns % 1'000'000'000) / 1000);
  for (size_t i = 0; i < f.dlc; ++i) s += fmt::format("{:02X}", f.data[i]);
  return s + " >";
}

bool parse_send(std::string_view body, CanFrame& out, std::string& error) {
  auto t = split_ws(body);
  if (t.size() < 3 || t[0] != "send") {
    error = "expected 'send ID DLC BYTES'";
    return false;
  }
  CanFrame f{};
  if (!parse_id(t[1], f, error)) return false;
  uint32_t dlc = 0;
  if (!parse_hex(t[2], dlc) || dlc > 8) {
    error = fmt::format("bad DLC '{}'", t[2]);
    return false;
  }
  if (!parse_bytes(t, 3, f, error)) return false;
  if (f.dlc != dlc) {
    error = fmt::format("DLC {} but {} data bytes", dlc, f.dlc);
    return false;
  }
  out = f;
  return true;
}

bool parse_frame(std::string_view body, CanFrame& out, int64_t& ts_ns, std::string& error) {
  auto t = split_ws(body);
  if (t.size() < 3 || t[0] != "frame") {
    error = "expected 'frame ID SECS.USECS BYTES'";
    return false;
  }
  CanFrame f{};
  if (!parse_id(t[1], f, error)) return false;
  const auto dot = t[2].find('.');
  int64_t sec = 0, usec = 0;
  auto r1 = std::from_chars(t[2].data(), t[2].data() + (dot == std::string_view::npos ? t[2].size() : dot), sec);
  if (r1.ec != std::errc() || dot == std::string_view::npos ||
      std::from_chars(t[2].data() + dot + 1, t[2].data() + t[2].size(), usec).ec != std::errc()) {
    error = fmt::format("bad timestamp '{}'", t[2]);
    return false;
  }
  if (!parse_bytes(t, 3, f, error)) return false;
  ts_ns = sec * 1'000'000'000 + usec * 1000;
  out = f;
  return true;
}

Url parse_url(std::string_view url) {
  constexpr std::string_view kScheme = "socketcand://";
  if (url.substr(0, kScheme.size()) != kScheme)
    throw TransportError(fmt::format("socketcand URL '{}' must start with {}", url, kScheme));
  std::string_view rest = url.substr(kScheme.size());
  const size_t slash = rest.find('/');
  if (slash == std::string_view::npos || slash + 1 >= rest.size())
    throw TransportError(fmt::format("socketcand URL '{}' names no bus (socketcand://HOST:PORT/BUS)", url));
  Url u;
  u.bus = std::string(rest.substr(slash + 1));
  std::string_view hp = rest.substr(0, slash);
  const size_t colon = hp.rfind(':');
  u.host = std::string(hp.substr(0, colon));
  if (colon != std::string_view::npos) {
    unsigned port = 0;
    auto [p, ec] = std::from_chars(hp.data() + colon + 1, hp.data() + hp.size(), port);
    if (ec != std::errc() || p != hp.data() + hp.size() || port == 0 || port > 65535)
      throw TransportError(fmt::format("socketcand URL '{}': bad port", url));
    u.port = static_cast<uint16_t>(port);
  }
  if (u.host.empty()) throw TransportError(fmt::format("socketcand URL '{}' names no host", url));
  if (u.bus.size() > 16) throw TransportError(fmt::format("socketcand URL '{}': bus name longer than 16", url));
  return u;
}

// ---------------------------------------------------------------- client

Client::Client(const Url& url, std::chrono::milliseconds handshake_timeout) : url_(url) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const std::string port = std::to_string(url.port);
  if (int rc = ::getaddrinfo(url.host.c_str(), port.c_str(), &hints, &res); rc != 0)
    throw TransportError(fmt::format("socketcand: cannot resolve '{}': {}", url.host, gai_strerror(rc)));
  std::string why = "no address";
  for (addrinfo* a = res; a; a = a->ai_next) {
    fd_ = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd_ < 0) continue;
    if (::connect(fd_, a->ai_addr, a->ai_addrlen) == 0) break;
    why = std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
  }
  ::freeaddrinfo(res);
  if (fd_ < 0) throw TransportError(fmt::format("socketcand: cannot connect to {}:{}: {}", url.host, url.port, why));
  const int one = 1;
  ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) | O_NONBLOCK);
  auto step = [&](const std::string& request, const std::string& what) {
    if (!request.empty() && !write_all(fd_, request))
      throw TransportError(fmt::format("socketcand {}:{}: connection lost during {}", url.host, url.port, what));
    const std::string reply = expect(handshake_timeout);
    const std::string wanted = request.empty() ? "hi" : "ok";
    if (reply != wanted)
      throw TransportError(fmt::format("socketcand {}:{}: {} answered '< {} >' instead of '< {} >'", url.host,
                                       url.port, what, reply, wanted));
  };
  try {
    step("", "greeting");
    step("< open " + url.bus + " >", "open " + url.bus);
    step("< rawmode >", "rawmode");
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
}

Client::~Client() {
  if (fd_ >= 0) ::close(fd_);
}

std::string Client::describe() const { return fmt::format("socketcand://{}:{}/{}", url_.host, url_.port, url_.bus); }

bool Client::read_some(int timeout_ms) {
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, timeout_ms);
  if (r <= 0) return true;
  char buf[4096];
  const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
  if (n == 0) return false;
  if (n < 0) return errno == EAGAIN || errno == EINTR;
  parser_.feed(std::string_view(buf, static_cast<size_t>(n)));
  return true;
}

std::string Client::expect(std::chrono::milliseconds timeout) {
  const int64_t end = mono_ms() + timeout.count();
  std::string garbage;
  for (;;) {
    if (auto m = parser_.next(garbage)) return *m;
    if (!garbage.empty()) throw TransportError("socketcand: server sent garbage: " + garbage);
    const int64_t left = end - mono_ms();
    if (left <= 0) throw TransportError(fmt::format("socketcand {}:{}: no answer within {} ms", url_.host, url_.port, timeout.count()));
    if (!read_some(static_cast<int>(left))) throw TransportError(fmt::format("socketcand {}:{}: server closed the connection", url_.host, url_.port));
  }
}

IoStatus Client::send(const CanFrame& frame) {
  if (!write_all(fd_, format_send(frame))) {
    last_error_ = fmt::format("socketcand send: {}", std::strerror(errno));
    return errno == EAGAIN ? IoStatus::kBusy : IoStatus::kClosed;
  }
  return IoStatus::kOk;
}

IoStatus Client::receive(TimedFrame& out, std::chrono::nanoseconds timeout) {
  const int64_t end = mono_ms() + (timeout.count() + 999'999) / 1'000'000;
  std::string garbage;
  for (;;) {
    for (;;) {
      auto m = parser_.next(garbage);
      if (!garbage.empty()) {
        last_error_ = "socketcand: server sent garbage: " + garbage;
        ++server_errors_;
      }
      if (!m) {
        if (garbage.empty()) break;
        continue;
      }
      if (m->rfind("frame ", 0) == 0) {
        CanFrame f;
        int64_t remote_ts = 0;
        std::string err;
        if (!parse_frame(*m, f, remote_ts, err)) {
          last_error_ = "socketcand: bad frame from server: " + err;
          ++server_errors_;
          continue;
        }
        if (!matches(filters_, f)) continue;
        // The server's clock is not ours; stamp the frame on arrival.
        out = TimedFrame{f, realtime_now_ns(), TimestampSource::kUserSpace};
        return IoStatus::kOk;
      }
      if (m->rfind("error", 0) == 0) {
        last_error_ = "socketcand server: " + *m;
        ++server_errors_;
      }
    }
    const int64_t left = end - mono_ms();
    if (left < 0) return IoStatus::kTimeout;
    if (!read_some(static_cast<int>(left))) {
      last_error_ = "socketcand: server closed the connection";
      return IoStatus::kClosed;
    }
    if (parser_.buffered() == 0 && mono_ms() >= end) return IoStatus::kTimeout;
  }
}

// ---------------------------------------------------------------- hub

struct Hub::Impl {
  enum class Mode { kNoBus, kBcm, kRaw };
  struct Conn {
    int fd = -1;
    Mode mode = Mode::kNoBus;
    std::string bus;
    StreamParser parser;
    int64_t raw_since_ms = 0;
    uint32_t garbage_strikes = 0;
  };
  int listen_fd = -1;
  std::map<int, Conn> conns;
  mutable std::mutex stats_mutex;
  HubStats stats;

  void reply(Conn& c, const std::string& s) { write_all(c.fd, s); }
  void error(Conn& c, const std::string& what) {
    {
      std::lock_guard l(stats_mutex);
      ++stats.protocol_errors;
    }
    reply(c, "< error " + what + " >");
  }
  void broadcast(const Conn& from, const CanFrame& f) {
    const std::string line = format_frame(f, realtime_now_ns());
    const int64_t now = mono_ms();
    std::lock_guard l(stats_mutex);
    ++stats.frames_in;
    for (auto& [fd, c] : conns) {
      // python-can reads the rawmode '< ok >' with a single recv(); a frame glued to it
      // would break its handshake, so a fresh client hears frames 50 ms after it.
      if (fd == from.fd || c.mode != Mode::kRaw || c.bus != from.bus || now - c.raw_since_ms < 50) continue;
      if (write_all(fd, line)) ++stats.frames_out;
    }
  }
  // Returns false when the connection must close.
  bool handle(Conn& c, const std::string& msg) {
    auto t = split_ws(msg);
    const std::string_view cmd = t.empty() ? std::string_view() : t[0];
    if (cmd == "echo") {
      reply(c, "< echo >");
    } else if (cmd == "open") {
      if (c.mode != Mode::kNoBus) {
        error(c, "bus already open");
      } else if (t.size() != 2 || t[1].size() > 16) {
        error(c, "usage: < open BUS >");
        return false;  // as socketcand: a failed open ends the connection
      } else {
        c.bus = std::string(t[1]);
        c.mode = Mode::kBcm;
        reply(c, "< ok >");
      }
    } else if (cmd == "rawmode") {
      if (c.mode == Mode::kNoBus) {
        error(c, "open a bus first");
      } else {
        c.mode = Mode::kRaw;
        c.raw_since_ms = mono_ms();
        reply(c, "< ok >");
      }
    } else if (cmd == "bcmmode") {
      if (c.mode == Mode::kNoBus) error(c, "open a bus first");
      else {
        c.mode = Mode::kBcm;
        reply(c, "< ok >");
      }
    } else if (cmd == "send") {
      CanFrame f;
      std::string err;
      if (c.mode == Mode::kNoBus) error(c, "open a bus first");
      else if (!parse_send(msg, f, err)) error(c, err);
      else broadcast(c, f);
    } else {
      error(c, fmt::format("unknown command '{}'", cmd.substr(0, 32)));
    }
    return true;
  }
};

Hub::Hub(const std::string& bind_address, uint16_t port) : impl_(std::make_unique<Impl>()) {
  impl_->listen_fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (impl_->listen_fd < 0) throw TransportError(fmt::format("socketcand hub: socket: {}", std::strerror(errno)));
  const int one = 1;
  ::setsockopt(impl_->listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  if (::inet_pton(AF_INET, bind_address.c_str(), &a.sin_addr) != 1)
    throw TransportError(fmt::format("socketcand hub: bad IPv4 address '{}'", bind_address));
  if (::bind(impl_->listen_fd, reinterpret_cast<sockaddr*>(&a), sizeof a) < 0 || ::listen(impl_->listen_fd, 16) < 0) {
    const std::string why = std::strerror(errno);
    ::close(impl_->listen_fd);
    throw TransportError(fmt::format("socketcand hub: cannot listen on {}:{}: {}", bind_address, port, why));
  }
  socklen_t len = sizeof a;
  ::getsockname(impl_->listen_fd, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
}

Hub::~Hub() {
  for (auto& [fd, c] : impl_->conns) ::close(fd);
  if (impl_->listen_fd >= 0) ::close(impl_->listen_fd);
}

HubStats Hub::stats() const {
  std::lock_guard l(impl_->stats_mutex);
  return impl_->stats;
}

void Hub::run(const std::atomic<bool>& stop) {
  Impl& s = *impl_;
  while (!stop.load()) {
    std::vector<pollfd> fds{{s.listen_fd, POLLIN, 0}};
    for (auto& [fd, c] : s.conns) fds.push_back({fd, POLLIN, 0});
    if (::poll(fds.data(), fds.size(), 50) <= 0) continue;
    if (fds[0].revents & POLLIN) {
      const int fd = ::accept4(s.listen_fd, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
      if (fd >= 0) {
        const int one = 1;
        ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        Impl::Conn fresh;
        fresh.fd = fd;
        auto& c = s.conns.emplace(fd, std::move(fresh)).first->second;
        {
          std::lock_guard l(s.stats_mutex);
          ++s.stats.clients_accepted;
        }
        s.reply(c, "< hi >");
      }
    }
    std::vector<int> closing;
    for (size_t i = 1; i < fds.size(); ++i) {
      if (!(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      Impl::Conn& c = s.conns.at(fds[i].fd);
      char buf[4096];
      const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
      if (n <= 0) {
        if (n == 0 || (errno != EAGAIN && errno != EINTR)) closing.push_back(c.fd);
        continue;
      }
      c.parser.feed(std::string_view(buf, static_cast<size_t>(n)));
      std::string garbage;
      bool keep = true;
      for (;;) {
        auto m = c.parser.next(garbage);
        if (!garbage.empty()) {
          s.error(c, "garbage: " + garbage);
          // A peer that keeps sending garbage is not speaking socketcand: drop it.
          if (++c.garbage_strikes > 16) keep = false;
        }
        if (!keep) break;
        if (!m) {
          if (garbage.empty()) break;
          continue;  // garbage was consumed; more messages may follow
        }
        keep = s.handle(c, *m);
        if (!keep) break;
      }
      if (!keep) {
        std::lock_guard l(s.stats_mutex);
        ++s.stats.clients_dropped;
        closing.push_back(c.fd);
      }
    }
    for (int fd : closing) {
      ::close(fd);
      s.conns.erase(fd);
    }
  }
}

}  // namespace clutch_hil::protocol::socketcand
