#include "drive/can/virtual_bus.hpp"

#include <algorithm>

namespace drive {

class VirtualBus::Endpoint : public CanBus {
 public:
  Endpoint(VirtualBus& bus, std::string name) : bus_(bus), name_(std::move(name)) {}
  ~Endpoint() override {
    stop();
    bus_.detach(this);
  }

  void set_handlers(FrameHandler on_frame, EventHandler on_event) override {
    std::lock_guard<std::mutex> lock(bus_.mutex_);
    on_frame_ = std::move(on_frame);
    on_event_ = std::move(on_event);
  }
  std::error_code start() override {
    std::lock_guard<std::mutex> lock(bus_.mutex_);
    started_ = true;
    return {};
  }
  void stop() override {
    std::unique_lock<std::mutex> lock(bus_.mutex_);
    started_ = false;
    // No handler of ours may run after stop(): wait out a delivery in progress.
    bus_.changed_.wait(lock, [&] { return !bus_.delivering_ || std::this_thread::get_id() == bus_.dispatcher_.get_id(); });
  }
  std::error_code send(const can_frame& frame) override {
    if (!bus_.submit(frame, this)) {
      std::lock_guard<std::mutex> lock(bus_.mutex_);
      ++stats_.tx_errors;
      return std::make_error_code(bus_.bus_off_ ? std::errc::network_down : std::errc::not_connected);
    }
    return {};
  }
  CanBusStats stats() const override {
    std::lock_guard<std::mutex> lock(bus_.mutex_);
    CanBusStats s = stats_;
    s.bus_off = bus_.bus_off_;
    return s;
  }
  std::string name() const override { return "virtual:" + name_; }

 private:
  friend class VirtualBus;
  VirtualBus& bus_;
  std::string name_;
  // Guarded by bus_.mutex_.
  FrameHandler on_frame_;
  EventHandler on_event_;
  bool started_ = false;
  CanBusStats stats_;
};

VirtualBus::VirtualBus(Clock clock) : clock_(std::move(clock)) {
  dispatcher_ = std::thread([this] { run(); });
}

VirtualBus::~VirtualBus() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  dispatcher_.join();
}

std::unique_ptr<CanBus> VirtualBus::open(std::string name) {
  auto endpoint = std::make_unique<Endpoint>(*this, std::move(name));
  std::lock_guard<std::mutex> lock(mutex_);
  endpoints_.push_back(endpoint.get());
  return endpoint;
}

void VirtualBus::detach(Endpoint* endpoint) {
  std::lock_guard<std::mutex> lock(mutex_);
  endpoints_.erase(std::remove(endpoints_.begin(), endpoints_.end(), endpoint), endpoints_.end());
  for (auto& q : queue_) {
    if (q.from == endpoint) q.from = nullptr;
  }
}

void VirtualBus::set_drop_filter(std::function<bool(const can_frame&)> drop) {
  std::lock_guard<std::mutex> lock(mutex_);
  drop_ = std::move(drop);
}

void VirtualBus::set_bus_off(bool off) {
  std::vector<std::pair<CanBus::EventHandler, BusEvent>> notify;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (bus_off_ == off) return;
    bus_off_ = off;
    const BusEvent e{off ? BusEvent::Kind::kBusOff : BusEvent::Kind::kRestarted,
                     off ? "virtual bus set bus-off" : "virtual bus restarted", clock_()};
    for (Endpoint* ep : endpoints_) {
      if (ep->started_ && ep->on_event_) notify.emplace_back(ep->on_event_, e);
    }
  }
  for (auto& [handler, event] : notify) handler(event);
}

bool VirtualBus::submit(const can_frame& frame, const Endpoint* from) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (bus_off_ || stop_) return false;
  if (from) const_cast<Endpoint*>(from)->stats_.tx_frames++;
  queue_.push_back({frame, from});
  changed_.notify_all();
  return true;
}

void VirtualBus::flush() {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return (queue_.empty() && !delivering_) || stop_; });
}

void VirtualBus::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    changed_.wait(lock, [&] { return stop_ || !queue_.empty(); });
    if (stop_) return;
    const Queued q = queue_.front();
    queue_.pop_front();
    if (drop_ && drop_(q.frame)) {
      for (Endpoint* ep : endpoints_) {
        if (ep != q.from) ++ep->stats_.lost;
      }
      changed_.notify_all();
      continue;
    }
    const api::Time t = clock_();
    // Snapshot the receivers, then deliver without the lock so handlers may send.
    std::vector<CanBus::FrameHandler> handlers;
    for (Endpoint* ep : endpoints_) {
      if (ep != q.from && ep->started_ && ep->on_frame_) {
        ++ep->stats_.rx_frames;
        handlers.push_back(ep->on_frame_);
      }
    }
    delivering_ = true;
    lock.unlock();
    for (const auto& h : handlers) h(q.frame, t);
    lock.lock();
    delivering_ = false;
    changed_.notify_all();
  }
}

}  // namespace drive
