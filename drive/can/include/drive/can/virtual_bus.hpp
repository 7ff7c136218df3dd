#pragma once
/// @file
/// An in-process CAN bus: endpoints opened on one VirtualBus see each other's frames (not their
/// own, as with SocketCAN), delivered in send order by one dispatcher thread, so handlers may
/// send from inside a handler without re-entrancy. For tests and the simulated default.

#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "drive/can/can_bus.hpp"

namespace drive {

class VirtualBus {
 public:
  explicit VirtualBus(Clock clock = steady_now);
  ~VirtualBus();
  VirtualBus(const VirtualBus&) = delete;
  VirtualBus& operator=(const VirtualBus&) = delete;

  /// A new endpoint; the VirtualBus must outlive it.
  std::unique_ptr<CanBus> open(std::string name);

  /// Test hook: frames for which `drop(frame)` is true vanish on the wire (counted as lost).
  void set_drop_filter(std::function<bool(const can_frame&)> drop);
  /// Puts the bus in bus-off (every send fails, every endpoint is told) or takes it out.
  void set_bus_off(bool off);
  /// Waits until every frame sent so far has been delivered.
  void flush();

 private:
  class Endpoint;
  friend class Endpoint;
  struct Queued {
    can_frame frame;
    const Endpoint* from;
  };
  bool submit(const can_frame& frame, const Endpoint* from);
  void detach(Endpoint* endpoint);
  void run();

  Clock clock_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Queued> queue_;
  std::vector<Endpoint*> endpoints_;
  std::function<bool(const can_frame&)> drop_;
  bool bus_off_ = false;
  bool stop_ = false;
  bool delivering_ = false;
  std::thread dispatcher_;
};

}  // namespace drive
