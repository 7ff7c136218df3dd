#pragma once
/// @file
/// server::StateBus: the one meeting point between the engine (writers) and the adapters
/// (REST, WebSocket, DDS, nav: readers). Thread-safe; every read returns a copy, so no lock is
/// ever held outside this class.

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "api/messages.hpp"

namespace server {

/// Construction options.
struct StateBusOptions {
  /// Points kept per trajectory series (estimated, ground truth); older points are dropped and
  /// SeriesSlice::first_seq moves on. 36,000 = 1 h at 10 Hz, ~2 MB per series, allocated at
  /// construction so memory does not grow as the series fills. (default: 36000)
  std::size_t trajectory_capacity = 36000;
  /// Points kept in the slip series. (default: 36000)
  std::size_t slip_capacity = 36000;
  /// Loop-closure events kept. (default: 1000)
  std::size_t loop_event_capacity = 1000;
};

/// Which trajectory series.
enum class TrajectoryKind : std::uint8_t { kEstimated, kGroundTruth };

/// A value with the version it was published at (version 0: nothing published yet).
template <typename T>
struct Versioned {
  std::uint64_t version = 0;
  T value{};
};

/// An incremental read of a series: the points with seq > `since`, oldest first.
template <typename Point>
struct SeriesSlice {
  std::vector<Point> points;
  std::uint64_t first_seq = 0;  ///< oldest seq still retained (0 when the series is empty)
  std::uint64_t last_seq = 0;   ///< newest seq (0 when nothing was ever appended): the next `since`
  /// True when points the caller asked for were already dropped (since + 1 < first_seq):
  /// the caller has a gap and should re-read from 0.
  bool truncated = false;
  /// True when `max_points` cut the slice short; read again from points.back().seq.
  bool more = false;
  /// Bumped each time retained points were rewritten in place (a loop-closure correction of
  /// the estimated trajectory): a reader holding points of an older revision re-reads from 0.
  std::uint64_t revision = 0;
};

/// The map: an opaque payload (the engine's or nav's encoding: grid + landmarks) with a version.
struct MapSnapshot {
  std::uint64_t version = 0;                   ///< 0: no map yet
  std::shared_ptr<const std::string> payload;  ///< never mutated once published
};

/// Every version counter at one instant; compare two to see what changed.
struct BusVersions {
  std::uint64_t state = 0;         ///< bumped by each publish_state
  std::uint64_t trajectory = 0;    ///< last seq of the estimated trajectory
  std::uint64_t ground_truth = 0;  ///< last seq of the ground-truth trajectory
  std::uint64_t slip = 0;          ///< last seq of the slip series
  std::uint64_t map = 0;           ///< map version
  std::uint64_t trajectory_revision = 0;  ///< revision of the estimated trajectory (rewrites)
  std::uint64_t loop_events = 0;   ///< last seq of the loop-event series
  bool closed = false;             ///< close() was called

  bool operator==(const BusVersions&) const = default;
};

class StateBus {
 public:
  /// Called after every change, on the writer's thread, with no StateBus lock held. Keep it short
  /// (e.g. post to an io_context); it may read the bus and may drop its own Subscription.
  using Listener = std::function<void(const BusVersions&)>;

  /// Keeps a listener registered; destroying (or reset()) unregisters it, and once that returns
  /// the listener is not running and never runs again.
  class Subscription {
   public:
    Subscription() = default;
    Subscription(Subscription&&) noexcept = default;
    Subscription& operator=(Subscription&& other) noexcept;
    Subscription(const Subscription&) = delete;
    Subscription& operator=(const Subscription&) = delete;
    ~Subscription() { reset(); }
    void reset();
    bool active() const { return static_cast<bool>(entry_); }

   private:
    friend class StateBus;
    struct Entry;
    explicit Subscription(std::shared_ptr<Entry> e) : entry_(std::move(e)) {}
    std::shared_ptr<Entry> entry_;
  };

  explicit StateBus(StateBusOptions options = {});
  ~StateBus();
  StateBus(const StateBus&) = delete;
  StateBus& operator=(const StateBus&) = delete;

  // ---- writers ----
  /// Replaces the latest state; returns its version (1, 2, ...).
  std::uint64_t publish_state(api::RobotState state);
  /// Appends a point; the bus assigns `seq` (1, 2, ... per series; point.seq is ignored). Returns it.
  std::uint64_t append_trajectory(TrajectoryKind kind, api::TrajectoryPoint point);
  std::uint64_t append_slip(api::SlipPoint point);
  /// Rewrites retained points of a series in place: each given point replaces (t, x, y, z,
  /// yaw) of the retained point with the same seq; seqs no longer retained (or never
  /// appended) are ignored. Bumps the series' revision and returns it (even when nothing
  /// matched, so that a reader re-reads).
  std::uint64_t rewrite_trajectory(TrajectoryKind kind, const std::vector<api::TrajectoryPoint>& points);
  /// Appends a loop-closure event; the bus assigns `seq`. Returns it.
  std::uint64_t append_loop_event(api::LoopEvent event);
  /// Publishes a new map payload; returns its version (1, 2, ...).
  std::uint64_t publish_map(std::shared_ptr<const std::string> payload);
  /// Wakes every waiter for good (shutdown); later waits return at once.
  void close();

  // ---- readers ----
  Versioned<api::RobotState> state() const;
  /// Points with seq > since, at most max_points of them (oldest first).
  SeriesSlice<api::TrajectoryPoint> trajectory_since(TrajectoryKind kind, std::uint64_t since,
                                                     std::size_t max_points = SIZE_MAX) const;
  SeriesSlice<api::SlipPoint> slip_since(std::uint64_t since, std::size_t max_points = SIZE_MAX) const;
  SeriesSlice<api::LoopEvent> loop_events_since(std::uint64_t since, std::size_t max_points = SIZE_MAX) const;
  MapSnapshot map() const;
  BusVersions versions() const;

  // ---- change notification ----
  /// Blocks until versions() differs from `seen` (or close(), or the timeout); returns the
  /// versions then. For a thread per consumer; the WebSocket layer rather uses subscribe().
  BusVersions wait_for_change(const BusVersions& seen, std::chrono::nanoseconds timeout) const;
  /// Registers a listener (see Listener).
  [[nodiscard]] Subscription subscribe(Listener listener);

 private:
  // A ring of `capacity` points allocated (and touched) up front, so that memory stays flat
  // while the series fills: the oldest point is at `head`, the newest `size - 1` after it.
  template <typename Point>
  struct Series {
    std::vector<Point> ring;
    std::size_t head = 0;
    std::size_t size = 0;
    std::uint64_t last_seq = 0;
    std::uint64_t revision = 0;
    explicit Series(std::size_t capacity) : ring(std::max<std::size_t>(1, capacity)) {}
    const Point& at(std::size_t i) const { return ring[(head + i) % ring.size()]; }
  };

  template <typename Point>
  static std::uint64_t append(Series<Point>& s, Point p);
  template <typename Point>
  static SeriesSlice<Point> since(const Series<Point>& s, std::uint64_t seq, std::size_t max_points);

  // Runs `under_lock` under the mutex, then wakes waiters and listeners; returns its result.
  template <class Write>
  std::uint64_t write(Write&& under_lock);
  BusVersions versions_locked() const;
  void notify(const BusVersions& v);

  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  Versioned<api::RobotState> state_;
  Series<api::TrajectoryPoint> estimated_;
  Series<api::TrajectoryPoint> ground_truth_;
  Series<api::SlipPoint> slip_;
  Series<api::LoopEvent> loop_events_;
  MapSnapshot map_;
  bool closed_ = false;

  std::mutex listeners_mutex_;
  std::vector<std::shared_ptr<Subscription::Entry>> listeners_;
};

}  // namespace server
