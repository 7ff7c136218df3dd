#include "server/state_bus.hpp"

#include <algorithm>
#include <utility>

namespace server {

// One registered listener. The recursive mutex is held while the listener runs, so reset()
// waits for a running call to finish (or, from inside the call itself, does not deadlock).
struct StateBus::Subscription::Entry {
  std::recursive_mutex mutex;
  Listener listener;  // empty once reset
};

StateBus::Subscription& StateBus::Subscription::operator=(Subscription&& other) noexcept {
  if (this != &other) {
    reset();
    entry_ = std::move(other.entry_);
  }
  return *this;
}

void StateBus::Subscription::reset() {
  if (!entry_) return;
  {
    std::lock_guard lock(entry_->mutex);
    entry_->listener = nullptr;
  }
  entry_.reset();
}

StateBus::StateBus(StateBusOptions options)
    : estimated_(options.trajectory_capacity),
      ground_truth_(options.trajectory_capacity),
      slip_(options.slip_capacity),
      loop_events_(options.loop_event_capacity) {}

StateBus::~StateBus() { close(); }

template <typename Point>
std::uint64_t StateBus::append(Series<Point>& s, Point p) {
  p.seq = ++s.last_seq;
  if (s.size < s.ring.size()) {
    s.ring[(s.head + s.size) % s.ring.size()] = std::move(p);
    ++s.size;
  } else {  // full: overwrite the oldest
    s.ring[s.head] = std::move(p);
    s.head = (s.head + 1) % s.ring.size();
  }
  return s.last_seq;
}

template <typename Point>
SeriesSlice<Point> StateBus::since(const Series<Point>& s, std::uint64_t seq, std::size_t max_points) {
  SeriesSlice<Point> out;
  out.last_seq = s.last_seq;
  out.revision = s.revision;
  if (s.size == 0) return out;
  out.first_seq = s.at(0).seq;
  out.truncated = seq + 1 < out.first_seq;
  if (seq >= s.last_seq) return out;
  // Seqs in the ring are consecutive, so the first wanted point is at a computed index.
  const std::uint64_t from = std::max(seq + 1, out.first_seq);
  const auto first = static_cast<std::size_t>(from - out.first_seq);
  const std::size_t available = s.size - first;
  const std::size_t n = std::min(available, max_points);
  out.points.reserve(n);
  for (std::size_t i = 0; i < n; ++i) out.points.push_back(s.at(first + i));
  out.more = n < available;
  return out;
}

template <class Write>
std::uint64_t StateBus::write(Write&& under_lock) {
  BusVersions v;
  std::uint64_t result = 0;
  {
    std::lock_guard lock(mutex_);
    result = under_lock();
    v = versions_locked();
  }
  changed_.notify_all();
  notify(v);
  return result;
}

std::uint64_t StateBus::publish_state(api::RobotState state) {
  return write([&] {
    state_.value = std::move(state);
    return ++state_.version;
  });
}

std::uint64_t StateBus::append_trajectory(TrajectoryKind kind, api::TrajectoryPoint point) {
  return write([&] {
    return append(kind == TrajectoryKind::kEstimated ? estimated_ : ground_truth_, std::move(point));
  });
}

std::uint64_t StateBus::append_slip(api::SlipPoint point) {
  return write([&] { return append(slip_, std::move(point)); });
}

std::uint64_t StateBus::rewrite_trajectory(TrajectoryKind kind, const std::vector<api::TrajectoryPoint>& points) {
  return write([&] {
    Series<api::TrajectoryPoint>& s = kind == TrajectoryKind::kEstimated ? estimated_ : ground_truth_;
    if (s.size > 0) {
      // Seqs in the ring are consecutive: the point of seq q is at index q - first.
      const std::uint64_t first = s.at(0).seq;
      for (const auto& p : points) {
        if (p.seq < first || p.seq > s.last_seq) continue;
        api::TrajectoryPoint& slot = s.ring[(s.head + static_cast<std::size_t>(p.seq - first)) % s.ring.size()];
        slot.t = p.t;
        slot.x = p.x;
        slot.y = p.y;
        slot.z = p.z;
        slot.yaw = p.yaw;
      }
    }
    return ++s.revision;
  });
}

std::uint64_t StateBus::append_loop_event(api::LoopEvent event) {
  return write([&] { return append(loop_events_, std::move(event)); });
}

std::uint64_t StateBus::publish_map(std::shared_ptr<const std::string> payload) {
  return write([&] {
    map_.payload = std::move(payload);
    return ++map_.version;
  });
}

void StateBus::close() {
  BusVersions v;
  {
    std::lock_guard lock(mutex_);
    if (closed_) return;
    closed_ = true;
    v = versions_locked();
  }
  changed_.notify_all();
  notify(v);
}

Versioned<api::RobotState> StateBus::state() const {
  std::lock_guard lock(mutex_);
  return state_;
}

SeriesSlice<api::TrajectoryPoint> StateBus::trajectory_since(TrajectoryKind kind, std::uint64_t seq,
                                                            std::size_t max_points) const {
  std::lock_guard lock(mutex_);
  return since(kind == TrajectoryKind::kEstimated ? estimated_ : ground_truth_, seq, max_points);
}

SeriesSlice<api::SlipPoint> StateBus::slip_since(std::uint64_t seq, std::size_t max_points) const {
  std::lock_guard lock(mutex_);
  return since(slip_, seq, max_points);
}

SeriesSlice<api::LoopEvent> StateBus::loop_events_since(std::uint64_t seq, std::size_t max_points) const {
  std::lock_guard lock(mutex_);
  return since(loop_events_, seq, max_points);
}

MapSnapshot StateBus::map() const {
  std::lock_guard lock(mutex_);
  return map_;
}

BusVersions StateBus::versions() const {
  std::lock_guard lock(mutex_);
  return versions_locked();
}

BusVersions StateBus::versions_locked() const {
  return {state_.version,   estimated_.last_seq,      ground_truth_.last_seq, slip_.last_seq,
          map_.version,     estimated_.revision,      loop_events_.last_seq,  closed_};
}

BusVersions StateBus::wait_for_change(const BusVersions& seen, std::chrono::nanoseconds timeout) const {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, timeout, [&] { return closed_ || !(versions_locked() == seen); });
  return versions_locked();
}

StateBus::Subscription StateBus::subscribe(Listener listener) {
  auto entry = std::make_shared<Subscription::Entry>();
  entry->listener = std::move(listener);
  std::lock_guard lock(listeners_mutex_);
  listeners_.push_back(entry);
  return Subscription(std::move(entry));
}

void StateBus::notify(const BusVersions& v) {
  std::vector<std::shared_ptr<Subscription::Entry>> targets;
  {
    std::lock_guard lock(listeners_mutex_);
    // Drop the entries whose Subscription is gone (only the bus still holds them).
    std::erase_if(listeners_, [](const auto& e) { return e.use_count() == 1; });
    targets = listeners_;
  }
  for (const auto& e : targets) {
    std::lock_guard lock(e->mutex);
    if (e->listener) e->listener(v);
  }
}

}  // namespace server
