#pragma once
/// @file
/// Builds the timed reference paths of the scenarios from driving instructions (straights, arcs,
/// turns in place, waits, polylines with rounded corners) and motion limits, with a speed profile
/// that respects acceleration and turn limits and starts and ends at rest.

#include <Eigen/Core>
#include <vector>

#include "sim/path.hpp"

namespace sim {

/// Limits of the speed profile.
struct MotionLimits {
  double cruise_mps = 0.4;              ///< top forward speed (m/s)
  double accel_mps2 = 0.4;              ///< forward acceleration and braking (m/s^2)
  double max_yaw_rate_radps = 0.7;      ///< yaw rate on arcs and in turns in place (rad/s)
  double yaw_accel_radps2 = 1.5;        ///< yaw acceleration of turns in place (rad/s^2)
  double max_lateral_accel_mps2 = 0.6;  ///< v^2 / R limit on arcs (m/s^2)
};

class PathBuilder {
 public:
  PathBuilder(const Eigen::Vector2d& start_xy, double start_yaw_rad, const MotionLimits& limits);

  /// Stand still for `seconds`.
  PathBuilder& wait(double seconds);
  /// Drive straight ahead.
  PathBuilder& straight(double length_m);
  /// Drive an arc of `radius_m` turning by `angle_rad` (positive: to the left).
  PathBuilder& arc(double radius_m, double angle_rad);
  /// Turn in place by `angle_rad` (positive: to the left).
  PathBuilder& spin(double angle_rad);
  /// Drive through `points` (the first is where the path goes first from the current position)
  /// with corners rounded to `corner_radius_m`; turns in place first when not facing the first
  /// point. Ends on the last point, facing along the last edge.
  PathBuilder& polyline(const std::vector<Eigen::Vector2d>& points, double corner_radius_m);
  /// Change the top speed from here on.
  PathBuilder& cruise(double mps);

  /// Where the path is now.
  Eigen::Vector2d position() const { return xy_; }
  double yaw() const { return yaw_; }

  /// Samples the whole path every dt seconds (t from 0).
  std::vector<PlanarPose> build(double dt_s = 0.01) const;

 private:
  struct Segment {
    enum class Kind { kStraight, kArc, kSpin, kWait } kind;
    double length = 0.0;     // m (straight, arc) | rad (spin, signed) | s (wait)
    double curvature = 0.0;  // 1/m, signed (arc)
    double cruise = 0.0;
    Eigen::Vector2d start_xy;
    double start_yaw = 0.0;
  };
  void push(Segment s);

  MotionLimits limits_;
  Eigen::Vector2d xy_;
  double yaw_;
  std::vector<Segment> segments_;
};

}  // namespace sim
