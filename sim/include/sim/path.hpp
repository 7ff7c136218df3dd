#pragma once
/// @file
/// Reference paths for the simulated robot: a planar path (x, y, yaw over time), smoothed and
/// differentiated by local quadratic fits, a feasibility check against the robot's limits, and a
/// tracking controller that turns the path into wheel speed commands.

#include <string>
#include <vector>

#include "api/samples.hpp"
#include "sim/diff_drive.hpp"

namespace sim {

struct PlanarPose {
  double t_s = 0.0;  ///< seconds from the path's own start
  double x_m = 0.0, y_m = 0.0, yaw_rad = 0.0;
};

/// Reference state at one time.
struct PathReference {
  double x_m = 0.0, y_m = 0.0, yaw_rad = 0.0;
  double v_mps = 0.0;        ///< forward speed along the heading
  double omega_radps = 0.0;  ///< yaw rate
};

class ReferencePath {
 public:
  /// Poses must be in time order with at least 3 distinct stamps; yaw is unwrapped here.
  /// smoothing_half_window_s: half width of the local fit window (s).
  /// Throws std::invalid_argument on bad input.
  explicit ReferencePath(std::vector<PlanarPose> poses, double smoothing_half_window_s = 0.25);

  /// From TUM body poses (first stamp becomes t = 0): the planar part, yaw from the quaternion.
  static ReferencePath from_stamped(const std::vector<api::StampedPose>& poses,
                                    double smoothing_half_window_s = 0.25);

  double duration_s() const { return poses_.back().t_s; }
  PathReference at(double t_s) const;
  const std::vector<PlanarPose>& poses() const { return poses_; }

 private:
  std::vector<PlanarPose> poses_;
  double half_window_s_;
};

/// Where a path asks more of the robot than it can do.
struct FeasibilityReport {
  bool feasible = true;
  int violations = 0;            ///< 10 ms checkpoints over a limit
  double worst_wheel_speed_radps = 0.0;
  double worst_wheel_accel_radps2 = 0.0;
  double first_violation_t_s = -1.0;
  std::string summary() const;
};
FeasibilityReport check_feasibility(const ReferencePath& path, const DiffDriveOptions& robot);

/// Kanayama-style tracking controller with the path's speed and yaw rate as feed-forward.
struct PathFollowerOptions {
  double k_x = 2.0;      ///< along-track gain (1/s)
  double k_y = 8.0;      ///< cross-track gain (1/m^2)
  double k_theta = 3.0;  ///< heading gain (1/m)
};

class PathFollower {
 public:
  PathFollower(const ReferencePath& path, const DiffDriveOptions& robot,
               const PathFollowerOptions& options = {});
  /// Wheel rate commands (left, right) in rad/s for the robot's state at path time t.
  Eigen::Vector2d command(double t_s, const BodyState& body) const;

 private:
  const ReferencePath& path_;
  DiffDriveRobot kinematics_;  // only for wheel_rates_for()
  PathFollowerOptions options_;
};

}  // namespace sim
