#pragma once
/// @file
/// server::dds::Bridge: robotd on DDS (Eclipse Cyclone DDS), wire-compatible with ROS 2 on
/// rmw_cyclonedds_cpp (docs/dds.md). It publishes what the StateBus holds (pose, odom, state at
/// every state version, slip at every new slip point) under `rt/<robot_name>/...` and feeds the
/// `cmd_vel` and `goal_pose` subscriptions into the CommandArbiter and the goal sink with the same
/// limits as REST. No Cyclone header here: the DDS entities live in bridge.cpp.

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

#include "api/messages.hpp"
#include "server/dds/names.hpp"
#include "api/time.hpp"
#include "server/command_arbiter.hpp"
#include "server/state_bus.hpp"

namespace server::dds {

/// Construction options (defaults on the fields).
struct BridgeOptions {
  /// DDS domain id, 0..232 (ROS_DOMAIN_ID). (default: 0)
  std::uint32_t domain_id = 0;
  /// The robot's namespace: topics are rt/<robot_name>/<topic>. ROS 2 name tokens (letters,
  /// digits, '_', not starting with a digit) separated by '/'. (default: "robot")
  std::string robot_name = "robot";
  /// Cyclone DDS configuration: XML text or a file URI ("file:///etc/robotd/cyclone.xml"), as
  /// CYCLONEDDS_URI takes it. Empty: Cyclone's own (CYCLONEDDS_URI or its defaults). A process
  /// configures a domain once: a second bridge on the same domain shares the first one's.
  std::string cyclone_config;
  /// Frame of published poses and the only frame goal_pose is accepted in. (default: "map")
  std::string map_frame = "map";
  /// Odometry's child frame (the twist's frame). (default: "base_link")
  std::string base_frame = "base_link";
  /// cmd_vel messages accepted per second at most (token bucket); the excess is dropped and
  /// counted. (default: 100)
  double cmd_vel_max_rate_hz = 100.0;
  /// cmd_vel burst size of the token bucket (messages). (default: 20)
  double cmd_vel_burst = 20.0;
  /// The time base of the StateBus stamps (robotd: drive::steady_now). Stamps on the wire are Unix
  /// time: the offset between this clock and the system clock is taken at construction.
  /// (default: std::chrono::steady_clock since its epoch)
  std::function<api::Time()> clock;
};

/// Hands a decoded, validated goal_pose to whoever keeps goals (robotd: the REST goal registry).
/// Returns an empty string when accepted, the reason otherwise.
using GoalSink = std::function<std::string(const api::GoalRequest& goal)>;

/// What the bridge has seen and done (for /metrics and tests).
struct BridgeCounters {
  std::uint64_t cmd_vel_received = 0;          ///< valid samples taken from rt/<ns>/cmd_vel
  std::uint64_t cmd_vel_accepted = 0;          ///< handed to CommandArbiter::teleop
  std::uint64_t cmd_vel_rejected_non_finite = 0;   ///< NaN/inf component (also counted by the arbiter)
  std::uint64_t cmd_vel_rejected_out_of_range = 0; ///< |v| > 5 m/s or |omega| > 10 rad/s (as REST)
  std::uint64_t cmd_vel_rejected_rate = 0;     ///< above cmd_vel_max_rate_hz (flood)
  std::uint64_t goal_pose_received = 0;
  std::uint64_t goal_pose_accepted = 0;
  std::uint64_t goal_pose_rejected_frame = 0;  ///< header.frame_id is not map_frame
  std::uint64_t goal_pose_rejected_invalid = 0;///< non-finite, out of range, not a unit quaternion
  std::uint64_t goal_pose_rejected_by_sink = 0;///< the goal sink refused it (e.g. e-stop latched)
  std::uint64_t pose_published = 0;
  std::uint64_t odom_published = 0;
  std::uint64_t state_published = 0;
  std::uint64_t slip_published = 0;
  std::uint64_t state_versions_skipped = 0;    ///< StateBus versions superseded before publication
  std::uint64_t write_errors = 0;              ///< dds_write failures
};

class Bridge {
 public:
  /// Creates the participant, topics, writers and readers, and starts publishing. `bus`,
  /// `arbiter` (and what `goal_sink` refers to) must outlive the bridge. Throws DdsError with
  /// Cyclone's reason when DDS cannot start, std::invalid_argument for bad options.
  Bridge(BridgeOptions options, StateBus& bus, CommandArbiter& arbiter, GoalSink goal_sink);
  /// Stops the publisher thread and deletes every DDS entity (listeners are done once it returns).
  ~Bridge();
  Bridge(const Bridge&) = delete;
  Bridge& operator=(const Bridge&) = delete;

  BridgeCounters counters() const;
  /// The counters in the Prometheus text format (robotd_dds_* families).
  std::string metrics_text() const;
  const BridgeOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// robotd's optional bridge: start() reports DDS being unavailable instead of throwing, so the
/// daemon keeps serving REST; metrics_text() and reset() are safe from any thread.
class BridgeSlot {
 public:
  BridgeSlot() = default;
  ~BridgeSlot() { reset(); }
  BridgeSlot(const BridgeSlot&) = delete;
  BridgeSlot& operator=(const BridgeSlot&) = delete;

  /// Starts a bridge (replacing any). Returns an empty string on success, the reason otherwise.
  std::string start(BridgeOptions options, StateBus& bus, CommandArbiter& arbiter, GoalSink goal_sink);
  /// Stops and deletes the bridge (no listener runs once it returns). Idempotent.
  void reset();
  bool running() const;
  /// Bridge::metrics_text(), or "" when no bridge runs.
  std::string metrics_text() const;

 private:
  mutable std::mutex mutex_;
  std::unique_ptr<Bridge> bridge_;
};

}  // namespace server::dds
