// In-memory CAN bus for unit tests and in-process runs: every frame one endpoint sends
// is queued, in order, at every other endpoint (as on a real bus, a sender does not hear
// itself). Thread-safe. Timestamps come from a clock the owner gives (a simulation clock
// in lockstep, so that runs are deterministic), or CLOCK_REALTIME by default.
#pragma once
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "clutch_hil/protocol/transport.hpp"

namespace clutch_hil::protocol {

class MemoryBus : public std::enable_shared_from_this<MemoryBus> {
 public:
  using Clock = std::function<int64_t()>;  // ns
  static std::shared_ptr<MemoryBus> create(std::string channel = "mem0", Clock clock = {});
  // A new endpoint on this bus. Endpoints keep the bus alive.
  std::unique_ptr<Transport> connect(size_t queue_limit = 65536);
  uint64_t frames_sent() const;

 private:
  struct Endpoint;
  class Port;
  MemoryBus(std::string channel, Clock clock) : channel_(std::move(channel)), clock_(std::move(clock)) {}
  void deliver(const Endpoint* from, const CanFrame& frame);
  void detach(Endpoint* e);

  std::string channel_;
  Clock clock_;
  mutable std::mutex mutex_;
  std::vector<std::shared_ptr<Endpoint>> endpoints_;
  uint64_t sent_ = 0;
};

}  // namespace clutch_hil::protocol
