#include "clutch_hil/protocol/memory_bus.hpp"

namespace clutch_hil::protocol {

struct MemoryBus::Endpoint {
  std::mutex mutex;
  std::condition_variable cv;
  std::deque<TimedFrame> queue;
  std::vector<IdFilter> filters;
  size_t limit = 0;
  uint64_t overflows = 0;
};

class MemoryBus::Port final : public Transport {
 public:
  Port(std::shared_ptr<MemoryBus> bus, std::shared_ptr<Endpoint> ep) : bus_(std::move(bus)), ep_(std::move(ep)) {}
  ~Port() override { bus_->detach(ep_.get()); }
  IoStatus send(const CanFrame& frame) override {
    bus_->deliver(ep_.get(), frame);
    return IoStatus::kOk;
  }
  IoStatus receive(TimedFrame& out, std::chrono::nanoseconds timeout) override {
    std::unique_lock lock(ep_->mutex);
    if (!ep_->cv.wait_for(lock, timeout, [&] { return !ep_->queue.empty(); })) return IoStatus::kTimeout;
    out = ep_->queue.front();
    ep_->queue.pop_front();
    return IoStatus::kOk;
  }
  void set_filters(const std::vector<IdFilter>& filters) override {
    std::lock_guard lock(ep_->mutex);
    ep_->filters = filters;
  }
  std::string channel() const override { return bus_->channel_; }
  std::string describe() const override { return "memory:" + bus_->channel_; }
  int64_t now_ns() const override { return bus_->clock_(); }

 private:
  std::shared_ptr<MemoryBus> bus_;
  std::shared_ptr<Endpoint> ep_;
};

std::shared_ptr<MemoryBus> MemoryBus::create(std::string channel, Clock clock) {
  if (!clock) clock = realtime_now_ns;
  return std::shared_ptr<MemoryBus>(new MemoryBus(std::move(channel), std::move(clock)));
}

std::unique_ptr<Transport> MemoryBus::connect(size_t queue_limit) {
  auto ep = std::make_shared<Endpoint>();
  ep->limit = queue_limit;
  std::lock_guard lock(mutex_);
  endpoints_.push_back(ep);
  return std::make_unique<Port>(shared_from_this(), ep);
}

uint64_t MemoryBus::frames_sent() const {
  std::lock_guard lock(mutex_);
  return sent_;
}

void MemoryBus::deliver(const Endpoint* from, const CanFrame& frame) {
  std::lock_guard lock(mutex_);  // one bus order for all receivers, as arbitration gives
  ++sent_;
  const TimedFrame tf{frame, clock_(), TimestampSource::kUserSpace};
  for (auto& ep : endpoints_) {
    if (ep.get() == from) continue;
    {
      std::lock_guard el(ep->mutex);
      if (!matches(ep->filters, frame)) continue;
      if (ep->queue.size() >= ep->limit) {
        ++ep->overflows;  // as a full socket buffer: the frame is lost for this receiver
        continue;
      }
      ep->queue.push_back(tf);
    }
    ep->cv.notify_one();
  }
}

void MemoryBus::detach(Endpoint* e) {
  std::lock_guard lock(mutex_);
  std::erase_if(endpoints_, [&](const auto& p) { return p.get() == e; });
}

}  // namespace clutch_hil::protocol
