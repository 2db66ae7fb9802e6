#include "clutch_hil/protocol/transport.hpp"

#include <ctime>

#include <fmt/format.h>

#include "clutch_hil/protocol/socketcan.hpp"
#include "clutch_hil/protocol/socketcand.hpp"

namespace clutch_hil::protocol {

std::string_view to_string(IoStatus s) {
  switch (s) {
    case IoStatus::kOk: return "ok";
    case IoStatus::kTimeout: return "timeout";
    case IoStatus::kBusy: return "busy";
    case IoStatus::kClosed: return "closed";
    case IoStatus::kError: return "error";
  }
  return "unknown";
}

bool matches(const std::vector<IdFilter>& filters, const CanFrame& f) {
  if (filters.empty()) return true;
  for (const auto& flt : filters)
    if ((f.id & flt.mask) == (flt.id & flt.mask)) return true;
  return false;
}

int64_t realtime_now_ns() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

std::unique_ptr<Transport> open_transport(std::string_view spec) {
  if (spec.empty()) throw TransportError("empty CAN bus spec (give an interface such as vcan0, or socketcand://HOST:PORT/BUS)");
  if (spec.rfind("socketcand://", 0) == 0) return std::make_unique<socketcand::Client>(socketcand::parse_url(spec));
  if (spec.rfind("socketcan:", 0) == 0) spec.remove_prefix(10);
  if (spec.find("://") != std::string_view::npos)
    throw TransportError(fmt::format("unknown CAN bus spec '{}' (use an interface name or socketcand://HOST:PORT/BUS)", spec));
  return std::make_unique<SocketCanTransport>(std::string(spec));
}

}  // namespace clutch_hil::protocol
