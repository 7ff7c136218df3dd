#pragma once
/// @file
/// Planar dead reckoning from wheel encoders, with the yaw rate taken from the gyro when one is
/// given. It is the motion prior of the visual pipelines and, alone, the baseline they must beat.

#include <Eigen/Geometry>
#include <optional>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"

namespace slam::odometry {

struct WheelOdometryOptions {
  double wheel_radius_m = 0.0825;  ///< wheel radius (m)
  double track_width_m = 0.40;     ///< wheel separation (m)
  /// Take the yaw rate from the gyro (bias estimated while the wheels stand still) instead of
  /// from the wheel speed difference, which slips.
  bool use_gyro = true;
  /// The wheels count as standing still below this speed (rad/s).
  double still_wheel_rate_radps = 0.02;
  Eigen::Isometry3d T_body_imu = Eigen::Isometry3d::Identity();
  /// Keep every pose in trajectory() (tools that write the whole run). false: keep only the
  /// latest, so a long-running daemon's memory stays flat. (default: true)
  bool keep_trajectory = true;

  static WheelOdometryOptions from_calibration(const api::Calibration& calibration);
};

/// Body motion from two consecutive wheel samples by differential-drive kinematics.
struct WheelTwist {
  double v_mps = 0.0;        ///< forward speed
  double omega_radps = 0.0;  ///< yaw rate from the wheel speed difference
};
WheelTwist wheel_twist(const api::WheelSample& previous, const api::WheelSample& current,
                       double wheel_radius_m, double track_width_m);

class WheelOdometry {
 public:
  explicit WheelOdometry(const WheelOdometryOptions& options);

  void push(const api::ImuSample& imu);
  /// Integrates the motion since the previous wheel sample; returns the new pose.
  const api::StampedPose& push(const api::WheelSample& wheels);

  /// Poses so far, one per wheel sample (T_world_body, world = the body's start pose); only the
  /// latest one unless options.keep_trajectory.
  const std::vector<api::StampedPose>& trajectory() const { return trajectory_; }
  /// Current gyro z-bias estimate in the body frame (rad/s).
  double gyro_bias_radps() const;
  /// Gyro samples buffered for the next wheel interval (bounded: at most 2000).
  std::size_t pending_gyro_samples() const { return gyro_.size(); }

 private:
  double gyro_yaw_increment(api::Time from, api::Time to);

  WheelOdometryOptions options_;
  std::optional<api::WheelSample> last_wheels_;
  struct GyroZ {
    api::Time t;
    double rate;
  };
  std::vector<GyroZ> gyro_;  // body-frame yaw rate samples not yet consumed
  double bias_sum_ = 0.0;
  int bias_count_ = 0;
  bool moving_ = false;
  double x_ = 0.0, y_ = 0.0, yaw_ = 0.0;
  std::vector<api::StampedPose> trajectory_;
};

}  // namespace slam::odometry
