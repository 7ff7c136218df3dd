#pragma once
/// @file
/// Local planning: a dynamic window approach (Fox, Burgard & Thrun 1997). Each cycle it samples
/// (v, omega) pairs reachable within one control period under the acceleration limits, rolls
/// each out at constant velocity over the horizon, and
/// - rejects it when the robot's disc would come closer than safety_margin_m to an occupied cell
///   or to a moving obstacle's predicted position (constant-velocity prediction), at any step of
///   the horizon (a robot already closer than the margin may only move away);
/// - caps its speed by the rollout's clearance (slows near obstacles) and by the distance left
///   to the goal;
/// - scores the rest by cross-track distance to the path, progress along it, heading, clearance
///   and distance to moving obstacles' predicted positions.
/// When no sample is admissible it brakes as hard as allowed, straight (safe = false).

#include <Eigen/Core>
#include <span>
#include <vector>

#include "nav/distance_field.hpp"

namespace nav {

struct LocalPlannerOptions {
  double max_speed_mps = 0.8;          ///< (m/s); the drive reaches 2.06 m/s (default 0.8)
  /// Forward speeds in (0, min_speed_mps) are not sampled: slower than this is stopping, so a
  /// boxed-in robot comes to rest instead of creeping ever slower (m/s) (default 0.05).
  double min_speed_mps = 0.05;
  double max_yaw_rate_radps = 1.2;     ///< (rad/s) (default 1.2)
  double max_accel_mps2 = 0.8;         ///< (m/s^2); below the snow road's 1.2 m/s^2 traction
  double max_decel_mps2 = 1.0;         ///< braking (m/s^2) (default 1.0)
  double max_yaw_accel_radps2 = 2.0;   ///< (rad/s^2) (default 2.0)
  double period_s = 0.1;               ///< control period: the window's width (s) (default 0.1)
  double horizon_s = 2.0;              ///< rollout length (s) (default 2.0)
  double rollout_step_s = 0.05;        ///< rollout resolution (s) (default 0.05)
  int speed_samples = 9;               ///< samples of v in the window (default 9)
  int yaw_rate_samples = 25;           ///< samples of omega in the window (default 25)
  double robot_radius_m = 0.34;        ///< disc covering the footprint (m); see PlannerOptions
  double safety_margin_m = 0.05;       ///< minimum clearance of any rollout (m) (default 0.05)
  /// Speed cap by clearance c (robot disc to obstacles over the rollout's first second):
  /// v <= max_speed * clamp((c - safety_margin) / (slow_clearance_m - safety_margin), 0.25, 1).
  double slow_clearance_m = 0.5;
  double goal_decel_mps2 = 0.5;        ///< v <= sqrt(2 a d) with d the path distance left
  double w_path = 6.0;                 ///< weight of the mean cross-track distance (per m)
  double w_progress = 1.0;             ///< weight of progress (per horizon at full speed)
  double w_heading = 0.6;              ///< weight of the end heading error (per pi)
  double w_clearance = 0.4;            ///< weight of 1 - clearance / clearance_scale_m
  double clearance_scale_m = 1.0;      ///< clearance beyond this scores no better (m)
  double w_dynamic = 3.0;              ///< weight of closeness to predicted moving obstacles
  double dynamic_scale_m = 1.0;        ///< predicted distance beyond this costs nothing (m)
};

/// A tracked moving obstacle: a disc with a constant-velocity prediction.
struct MovingObstacle {
  Eigen::Vector2d position_m = Eigen::Vector2d::Zero();     ///< centre now (world xy)
  Eigen::Vector2d velocity_mps = Eigen::Vector2d::Zero();   ///< (world xy)
  double radius_m = 0.3;                                    ///< disc covering it (m)
};

/// The robot as the local planner sees it.
struct LocalState {
  double x_m = 0.0, y_m = 0.0, yaw_rad = 0.0;  ///< pose (world)
  double v_mps = 0.0;                          ///< current forward speed
  double omega_radps = 0.0;                    ///< current yaw rate
};

struct LocalCommand {
  double v_mps = 0.0;
  double omega_radps = 0.0;
  bool safe = false;            ///< an admissible sample was found (false: braking)
  int admissible = 0;           ///< number of admissible samples
  double clearance_m = 0.0;     ///< the chosen rollout's minimum clearance (m)
  std::vector<Eigen::Vector2d> rollout;  ///< the chosen rollout (world xy)
};

class LocalPlanner {
 public:
  explicit LocalPlanner(const LocalPlannerOptions& options) : options_(options) {}

  /// One decision. `path`: the global path (world xy, densely sampled, e.g. every 0.1 m), with
  /// `path_index` the segment nearest to the robot; `field`: distances to occupied cells around
  /// the robot; `distance_to_goal_m`: path distance left (caps the speed).
  LocalCommand choose(const LocalState& state, std::span<const Eigen::Vector2d> path,
                      std::size_t path_index, double distance_to_goal_m, const DistanceField& field,
                      std::span<const MovingObstacle> moving) const;

  /// Clearance (m) of the robot disc at xy from occupied cells: field distance - radius - half
  /// a cell (the field measures between cell centres).
  double static_clearance(const DistanceField& field, const Eigen::Vector2d& xy, double resolution_m) const;

  const LocalPlannerOptions& options() const { return options_; }

 private:
  LocalPlannerOptions options_;
};

}  // namespace nav
