#pragma once
/// @file
/// server::daemon::Daemon: robotd's composition root. From a Config it builds the source
/// (sim::LiveWorld or a dataset replay), the drive (CANopen WheelDriver over the in-process virtual
/// bus with simulated CiA 402 nodes, SocketCAN or the UDP tunnel), the estimator (WheelOdometry),
/// the StateBus and the CommandArbiter, and runs their threads. The HTTP/WebSocket server is not
/// part of it: it is given state_bus(), arbiter(), the reset callback and config().api.

#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <variant>

#include "api/messages.hpp"
#include "api/samples.hpp"
#include "drive/wheel_driver.hpp"
#include "server/command_arbiter.hpp"
#include "server/daemon/config.hpp"
#include "server/daemon/logger.hpp"
#include "server/state_bus.hpp"
#include "slam/system.hpp"

namespace server::daemon {

/// What a test may put in place of the real parts (tests/server/daemon). Empty members: the
/// real ones.
struct DaemonSeams {
  /// Builds the SLAM pipeline from the options the configuration gives (it may wrap
  /// slam::create_system, e.g. to add loop corrections to its estimates); empty:
  /// slam::create_system.
  std::function<std::unique_ptr<slam::System>(const slam::SystemOptions&, const api::Calibration&,
                                              slam::EstimateCallback)>
      make_system;
};

class Daemon {
 public:
  /// Builds everything (nothing runs yet). Throws ConfigError / std::runtime_error with a clear
  /// message when the configuration cannot be realized (unknown scenario, unreadable dataset...).
  Daemon(Config config, Logger logger, DaemonSeams seams = {});
  ~Daemon();  ///< stop()
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Starts the source, the drive and the threads (state 30 Hz, trajectory 10 Hz, arbiter 50 Hz).
  /// Returns an empty string on success, the reason otherwise (then stop() cleans up).
  std::string start();
  /// Wheels to zero first (arbiter e-stop, WheelDriver::stop), then the threads joined, then the
  /// trajectory written to output.trajectory_path and the map to slam.save_map when configured.
  /// Idempotent.
  void stop();
  bool running() const;

  // ---- the seam for the HTTP/WebSocket server and the DDS bridge ----
  StateBus& state_bus();
  CommandArbiter& arbiter();
  /// Restarts the estimator, anchored at the current estimated pose (POST /slam/reset).
  void reset_slam();
  std::function<void()> slam_reset_callback() { return [this] { reset_slam(); }; }
  /// Writes the loop closure's map to slam.save_map now, while the pipeline runs (POST
  /// /slam/map/save): a consistent snapshot (slam::System::save_map), through a temporary file
  /// and a rename; the tracking thread is not held up, the caller waits for the file. Never
  /// another path. An api::ErrorCode::kConflict error when loop closure is off, no
  /// slam.save_map is configured, the pipeline has no keyframes yet or robotd is not running;
  /// kInternal when the file cannot be written. One save at a time (also with the one on stop).
  std::variant<api::MapSaved, api::ApiError> save_map();
  /// A new goal for the navigator (HandlerOptions::start_goal): "" when it takes it, else why
  /// not (no navigator, outside the map, inside an obstacle, not tracking...).
  std::string start_goal(const api::Goal& goal);
  /// The client canceled goal `goal_id` (HandlerOptions::cancel_goal).
  void cancel_goal(const std::string& goal_id);
  /// Receives the navigator's word on the goal it pursues (id as start_goal got it, status,
  /// reason, distance remaining (m), ETA (s)), on the navigation thread, at 10 Hz while a goal
  /// runs and once when it ends. Set before start().
  using GoalProgressListener =
      std::function<void(const std::string& goal_id, api::GoalStatus status, const std::string& reason,
                         double distance_remaining_m, double eta_s)>;
  void set_goal_progress_listener(GoalProgressListener listener);
  const Config& config() const;

  // ---- introspection (tests, /metrics) ----
  /// Sim only: the true body pose; nullopt for a dataset source.
  std::optional<api::StampedPose> ground_truth() const;
  /// nullopt when there is no drive (dataset replay).
  std::optional<drive::DriverState> drive_state() const;
  /// Sim transport only: the last wheel speeds (rad/s at the wheel) the simulated drives applied
  /// to the simulated wheels (left, right).
  std::array<double, 2> sim_wheel_speeds_radps() const;
  /// The daemon's own /metrics lines (Prometheus text): teleop-in to wheel-command-out latency
  /// (arbiter decision to the drive's RPDO frames written, over the last 4096 teleop commands)
  /// and the SLAM thread's counters (frames dropped when behind, late samples, estimates, stale
  /// estimates of a pipeline already reset, loop corrections by kind).
  std::string metrics_text() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace server::daemon
