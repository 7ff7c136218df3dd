#include "slam/odometry/wheel_odometry.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace slam::odometry {

WheelOdometryOptions WheelOdometryOptions::from_calibration(const api::Calibration& c) {
  WheelOdometryOptions o;
  o.wheel_radius_m = c.wheel_radius_m;
  o.track_width_m = c.track_width_m;
  o.T_body_imu = c.T_body_imu;
  return o;
}

WheelTwist wheel_twist(const api::WheelSample& prev, const api::WheelSample& cur,
                       double wheel_radius_m, double track_width_m) {
  const double dt = api::seconds_between(cur.t, prev.t);
  if (!(dt > 0.0)) return {};
  const double v_left = wheel_radius_m * (cur.left_rad - prev.left_rad) / dt;
  const double v_right = wheel_radius_m * (cur.right_rad - prev.right_rad) / dt;
  return {0.5 * (v_left + v_right), (v_right - v_left) / track_width_m};
}

WheelOdometry::WheelOdometry(const WheelOdometryOptions& options) : options_(options) {
  if (!(options.wheel_radius_m > 0.0) || !(options.track_width_m > 0.0)) {
    throw std::invalid_argument("wheel odometry: wheel radius and track width must be > 0");
  }
}

double WheelOdometry::gyro_bias_radps() const {
  return bias_count_ > 0 ? bias_sum_ / bias_count_ : 0.0;
}

void WheelOdometry::push(const api::ImuSample& imu) {
  // Yaw rate about the body's z axis.
  const double rate = (options_.T_body_imu.linear() * imu.gyro_radps).z();
  if (!gyro_.empty() && imu.t <= gyro_.back().t) return;  // stale or repeated sample
  gyro_.push_back({imu.t, rate});
  if (!moving_) {
    bias_sum_ += rate;
    ++bias_count_;
  }
}

double WheelOdometry::gyro_yaw_increment(api::Time from, api::Time to) {
  // Each gyro sample stands for the rate over the interval that ends at its stamp.
  double yaw = 0.0;
  const double bias = gyro_bias_radps();
  for (std::size_t k = 1; k < gyro_.size(); ++k) {
    const api::Time a = std::max(gyro_[k - 1].t, from);
    const api::Time b = std::min(gyro_[k].t, to);
    if (b > a) yaw += (gyro_[k].rate - bias) * api::seconds_between(b, a);
  }
  // Keep the last sample at or before `to` as the start of the next interval.
  std::size_t keep = 0;
  while (keep + 1 < gyro_.size() && gyro_[keep + 1].t <= to) ++keep;
  gyro_.erase(gyro_.begin(), gyro_.begin() + static_cast<std::ptrdiff_t>(keep));
  return yaw;
}

const api::StampedPose& WheelOdometry::push(const api::WheelSample& wheels) {
  if (!last_wheels_) {
    last_wheels_ = wheels;
    trajectory_.push_back(api::StampedPose{wheels.t, Eigen::Vector3d::Zero(), {0, 0, 0, 1}});
    return trajectory_.back();
  }
  const double dt = api::seconds_between(wheels.t, last_wheels_->t);
  if (!(dt > 0.0)) return trajectory_.back();
  const WheelTwist tw =
      wheel_twist(*last_wheels_, wheels, options_.wheel_radius_m, options_.track_width_m);
  const double wheel_rate = std::max(std::abs(wheels.left_rad - last_wheels_->left_rad),
                                     std::abs(wheels.right_rad - last_wheels_->right_rad)) / dt;
  moving_ = wheel_rate > options_.still_wheel_rate_radps;

  const bool have_gyro =
      options_.use_gyro && gyro_.size() >= 2 && gyro_.front().t <= last_wheels_->t &&
      gyro_.back().t >= wheels.t;
  const double dyaw = have_gyro ? gyro_yaw_increment(last_wheels_->t, wheels.t)
                                : tw.omega_radps * dt;
  if (!have_gyro) {
    // Unused gyro samples must not pile up (a gyro stream that lags the wheels, or no wheels
    // motion to consume it): keep the last one at or before this wheel sample, and at most
    // kMaxPendingGyro in all.
    constexpr std::size_t kMaxPendingGyro = 2000;
    std::size_t drop = 0;
    while (drop + 1 < gyro_.size() && gyro_[drop + 1].t <= wheels.t) ++drop;
    if (gyro_.size() - drop > kMaxPendingGyro) drop = gyro_.size() - kMaxPendingGyro;
    gyro_.erase(gyro_.begin(), gyro_.begin() + static_cast<std::ptrdiff_t>(drop));
  }
  // Advance along the arc with the mean heading of the interval.
  const double heading = yaw_ + 0.5 * dyaw;
  x_ += tw.v_mps * dt * std::cos(heading);
  y_ += tw.v_mps * dt * std::sin(heading);
  yaw_ = std::remainder(yaw_ + dyaw, 2.0 * M_PI);
  last_wheels_ = wheels;

  api::StampedPose pose;
  pose.t = wheels.t;
  pose.p = Eigen::Vector3d(x_, y_, 0.0);
  pose.q_xyzw = Eigen::Vector4d(0.0, 0.0, std::sin(0.5 * yaw_), std::cos(0.5 * yaw_));
  if (!options_.keep_trajectory) trajectory_.clear();
  trajectory_.push_back(pose);
  return trajectory_.back();
}

}  // namespace slam::odometry
