#pragma once
/// @file
/// nav::Navigator: goals in, (v, omega) suggestions and goal status out. It keeps the occupancy
/// grid (from depth frames and the camera pose), plans a global path on it (A*), follows the
/// path with a dynamic window local planner that also avoids tracked moving obstacles, and runs
/// the goal lifecycle: accepted -> active -> succeeded | aborted | canceled.
///
/// Usage (the daemon; a simulation harness does the same):
///   auto nav = nav::create_navigator(options);
///   on every pose:        nav->update_pose(t, T_world_body, tracking_ok);
///   on every depth frame: nav->update_depth(t, depth, intrinsics, T_world_camera);
///   at 10 Hz:             auto r = nav->step(now);
///                         if (r.drive) arbiter.suggest_goal(r.v_mps, r.omega_radps);
///                         else arbiter.clear_goal();   // no goal, or it just ended
///   GET /map:             nav->grid_snapshot();  (and planned_path() for the overlay)
///
/// Threads: every method is thread-safe; they are serialized by one internal mutex.
/// update_depth() holds it while integrating the frame (about 1-5 ms at 160 x 120 rays), so call
/// it from the frame thread, not from a latency-critical one. step() does the planning.

#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "api/calibration.hpp"
#include "api/messages.hpp"
#include "api/samples.hpp"
#include "api/time.hpp"
#include "nav/global_planner.hpp"
#include "nav/local_planner.hpp"
#include "nav/obstacle_tracker.hpp"
#include "nav/occupancy_grid.hpp"

namespace nav {

/// A navigation goal in the map (world) frame.
struct Goal {
  double x_m = 0.0;
  double y_m = 0.0;
  std::optional<double> yaw_rad;  ///< final heading (rad); nullopt: any heading
};

/// Where the current (or last) goal stands.
struct GoalStatus {
  std::uint64_t goal_id = 0;  ///< 1, 2, ... per accepted goal; 0: no goal was ever accepted
  api::GoalStatus state = api::GoalStatus::kCanceled;  ///< meaningless while goal_id == 0
  std::string reason;         ///< why it was aborted or canceled; empty otherwise
  double distance_remaining_m = std::numeric_limits<double>::quiet_NaN();  ///< along the path (m)
  double eta_s = std::numeric_limits<double>::quiet_NaN();  ///< distance / expected speed (s)
  /// Succeeded, aborted or canceled.
  bool finished() const {
    return goal_id != 0 && (state == api::GoalStatus::kSucceeded || state == api::GoalStatus::kAborted ||
                            state == api::GoalStatus::kCanceled);
  }
};

struct SetGoalResult {
  bool accepted = false;
  std::string reason;                  ///< why it was rejected; empty when accepted
  std::uint64_t goal_id = 0;           ///< the new goal's id (accepted only)
  std::uint64_t preempted_goal_id = 0; ///< the goal it replaced (now canceled); 0 for none
};

/// What step() decided.
struct StepResult {
  /// true: a goal is being pursued; send (v, omega) as the goal suggestion (it may be zero while
  /// waiting). false: no goal (idle, or it has just finished): stop suggesting.
  bool drive = false;
  double v_mps = 0.0;        ///< forward speed (m/s)
  double omega_radps = 0.0;  ///< yaw rate (rad/s), counter-clockwise positive
  bool safe = true;          ///< false: no safe command existed, the robot brakes
  bool replanned = false;    ///< the global path was (re)planned in this step
  /// Minimum clearance (m) of the robot disc over the chosen command's rollout (NaN: none).
  double clearance_m = std::numeric_limits<double>::quiet_NaN();
  GoalStatus status;
};

struct NavigatorOptions {
  GridOptions grid;
  PlannerOptions planner;
  LocalPlannerOptions local;
  TrackerOptions tracker;
  double goal_tolerance_m = 0.15;        ///< position reached within this (m) (default 0.15)
  double yaw_tolerance_rad = 0.1;        ///< final heading within this, when asked (rad)
  double replan_period_s = 1.0;          ///< replan at least this often (s) (default 1.0)
  /// Abort when no safe command or no path existed for this long (s) (default 10).
  double blocked_timeout_s = 10.0;
  /// Abort when tracking has been lost (or no pose arrived) for this long (s); the robot stops
  /// at once in any case (default 1.0).
  double tracking_lost_timeout_s = 1.0;
  double pose_timeout_s = 0.5;           ///< a pose older than this counts as lost (s)
  double path_spacing_m = 0.1;           ///< the global path is resampled at this spacing (m)
  double local_window_m = 6.0;           ///< half-size of the local distance field (m)
  /// Moving obstacles' predicted positions (0.5 .. this, every 0.5 s) cost extra to the global
  /// planner (s); 0 disables (default 2.0).
  double predict_for_planner_s = 2.0;
  double heading_gain = 1.5;             ///< final turn in place: omega = gain * yaw error
};

class Navigator {
 public:
  virtual ~Navigator() = default;

  /// Accepts a goal or rejects it with a reason: a non-finite coordinate, no tracked pose, off
  /// the grid, or inside an obstacle (an occupied cell within the robot's radius). An accepted
  /// goal preempts (cancels) the current one.
  virtual SetGoalResult set_goal(const Goal& goal) = 0;
  /// Cancels the current goal (accepted or active); no effect otherwise.
  virtual void cancel(const std::string& reason = "canceled") = 0;
  /// The latest body pose and whether the SLAM is tracking (false: lost, dead reckoning).
  virtual void update_pose(api::Time t, const Eigen::Isometry3d& T_world_body, bool tracking_ok) = 0;
  /// The world the poses are given in was re-expressed (a loop correction): T_new_old maps a
  /// point's old world coordinates to its new ones (at the robot, where it matters most). The
  /// grid moves with it (its planar part: heading and x, y), tracked obstacles are dropped (they
  /// are found again within frames) and the path is planned again on the next step; the goal
  /// stays where it was given. A non-finite motion is ignored (returns false).
  virtual bool apply_correction(const Eigen::Isometry3d& T_new_old) = 0;
  /// Integrates a depth image (kDepthU16 or kDepthF32) seen from T_world_camera.
  virtual GridUpdateStats update_depth(api::Time t, const api::Image& depth,
                                       const api::CameraIntrinsics& intrinsics,
                                       const Eigen::Isometry3d& T_world_camera) = 0;
  /// The same for a camera frame (its depth image and stamp; a frame without depth is rejected).
  GridUpdateStats update_frame(const api::ImageFrame& frame, const api::CameraIntrinsics& intrinsics,
                               const Eigen::Isometry3d& T_world_camera) {
    return update_depth(frame.t, frame.depth, intrinsics, T_world_camera);
  }
  /// One planning and control cycle at time `now` (call at 1 / LocalPlannerOptions::period_s,
  /// 10 Hz by default).
  virtual StepResult step(api::Time now) = 0;

  virtual GoalStatus status() const = 0;
  /// The grid for GET /map (cropped to what has been seen).
  virtual GridSnapshot grid_snapshot() const = 0;
  /// The global path being followed (world xy, m); empty without an active goal.
  virtual std::vector<Eigen::Vector2d> planned_path() const = 0;
  /// Tracked obstacle clusters (moving or not) around the robot.
  virtual std::vector<TrackedObstacle> tracked_obstacles() const = 0;
};

/// Throws std::invalid_argument on invalid options (see OccupancyGrid).
std::unique_ptr<Navigator> create_navigator(const NavigatorOptions& options);

}  // namespace nav
