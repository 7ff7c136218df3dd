#pragma once
// Test helper: collects the frames and events a CanBus delivers on its receive thread, and waits
// for them with a condition variable (generous time-outs; nothing here measures time).

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <vector>

#include "drive/can/can_bus.hpp"

namespace drive::testing {

class FrameCollector {
 public:
  static constexpr std::chrono::seconds kTimeout{30};

  CanBus::FrameHandler frame_handler() {
    return [this](const can_frame& f, api::Time) {
      std::lock_guard<std::mutex> lock(mutex_);
      frames_.push_back(f);
      changed_.notify_all();
    };
  }
  CanBus::EventHandler event_handler() {
    return [this](const BusEvent& e) {
      std::lock_guard<std::mutex> lock(mutex_);
      events_.push_back(e);
      changed_.notify_all();
    };
  }
  void attach(CanBus& bus) { bus.set_handlers(frame_handler(), event_handler()); }

  /// True when at least n frames arrived within the time-out.
  bool wait_frames(std::size_t n) {
    std::unique_lock<std::mutex> lock(mutex_);
    return changed_.wait_for(lock, kTimeout, [&] { return frames_.size() >= n; });
  }
  bool wait_events(std::size_t n) {
    std::unique_lock<std::mutex> lock(mutex_);
    return changed_.wait_for(lock, kTimeout, [&] { return events_.size() >= n; });
  }
  std::vector<can_frame> frames() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return frames_;
  }
  std::vector<BusEvent> events() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return events_;
  }

 private:
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::vector<can_frame> frames_;
  std::vector<BusEvent> events_;
};

inline bool same_frame(const can_frame& a, const can_frame& b) {
  if (a.can_id != b.can_id || a.can_dlc != b.can_dlc) return false;
  for (int i = 0; i < a.can_dlc && i < CAN_MAX_DLEN; ++i) {
    if (a.data[i] != b.data[i]) return false;
  }
  return true;
}

}  // namespace drive::testing
