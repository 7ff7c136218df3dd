#include "drive/kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace drive {

DiffDriveKinematics::DiffDriveKinematics(DiffDriveConfig config) : config_(config) {
  auto positive = [](double x) { return std::isfinite(x) && x > 0.0; };
  if (!positive(config_.wheel_radius_m)) throw std::invalid_argument("wheel_radius_m must be > 0");
  if (!positive(config_.track_width_m)) throw std::invalid_argument("track_width_m must be > 0");
  if (!positive(config_.gear_ratio)) throw std::invalid_argument("gear_ratio must be > 0");
  if (!positive(config_.counts_per_motor_rev)) throw std::invalid_argument("counts_per_motor_rev must be > 0");
  if (std::abs(config_.left_polarity) != 1 || std::abs(config_.right_polarity) != 1) {
    throw std::invalid_argument("wheel polarity must be +1 or -1");
  }
  counts_per_wheel_rad_ = config_.counts_per_motor_rev * config_.gear_ratio / (2.0 * std::numbers::pi);
}

WheelSpeeds DiffDriveKinematics::to_wheels(BodyVelocity b) const {
  const double half = 0.5 * config_.track_width_m;
  return {(b.v_mps - b.omega_radps * half) / config_.wheel_radius_m,
          (b.v_mps + b.omega_radps * half) / config_.wheel_radius_m};
}

BodyVelocity DiffDriveKinematics::to_body(WheelSpeeds w) const {
  const double r = config_.wheel_radius_m;
  return {0.5 * r * (w.left_radps + w.right_radps), r * (w.right_radps - w.left_radps) / config_.track_width_m};
}

double DiffDriveKinematics::wheel_to_counts_per_s(int axis, double wheel_radps) const {
  const int pol = axis == 0 ? config_.left_polarity : config_.right_polarity;
  return pol * wheel_radps * counts_per_wheel_rad_;
}

double DiffDriveKinematics::counts_per_s_to_wheel(int axis, double counts_per_s) const {
  const int pol = axis == 0 ? config_.left_polarity : config_.right_polarity;
  return pol * counts_per_s / counts_per_wheel_rad_;
}

double DiffDriveKinematics::counts_to_wheel_rad(int axis, double counts) const {
  return counts_per_s_to_wheel(axis, counts);
}

RateLimiter::RateLimiter(AxisLimits limits) : limits_(limits) {}

void RateLimiter::reset(double velocity) {
  v_ = velocity;
  a_ = 0.0;
}

double RateLimiter::step(double target, double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt)) return v_;
  if (!std::isfinite(target)) target = 0.0;
  target = std::clamp(target, -limits_.max_velocity_radps, limits_.max_velocity_radps);
  const double err = target - v_;
  const double dir = err > 0 ? 1.0 : (err < 0 ? -1.0 : 0.0);
  // Moving away from zero speeds up (accel limit); toward zero slows down (decel limit).
  const bool slowing = (v_ > 0 && dir < 0) || (v_ < 0 && dir > 0);
  const double a_max = slowing ? limits_.max_decel_radps2 : limits_.max_accel_radps2;
  const double j = limits_.max_jerk_radps3;

  if (j <= 0.0) {  // acceleration limit only
    const double dv = std::clamp(err, -a_max * dt, a_max * dt);
    v_ += dv;
    a_ = dv / dt;
    return v_;
  }
  // Track the curve a = sqrt(2 j e): ramping the acceleration down from it at full jerk arrives at
  // the target exactly (e: what remains after this step's share at the present acceleration).
  const double e = err - a_ * dt;
  double a_des = 0.0;
  if (e > 0) a_des = std::min(a_max, std::sqrt(2.0 * j * e));
  else if (e < 0) a_des = -std::min(a_max, std::sqrt(-2.0 * j * e));
  const double da = std::clamp(a_des - a_, -j * dt, j * dt);
  double a_next = std::clamp(a_ + da, -std::max(limits_.max_accel_radps2, limits_.max_decel_radps2),
                             std::max(limits_.max_accel_radps2, limits_.max_decel_radps2));
  double v_next = v_ + 0.5 * (a_ + a_next) * dt;
  // Arrive: the step would cross the target, and the acceleration is small enough to drop.
  if ((target - v_next) * err <= 0.0 || std::abs(target - v_next) < 1e-9) {
    v_next = target;
    a_next = 0.0;
  }
  v_ = v_next;
  a_ = a_next;
  return v_;
}

std::int64_t EncoderAccumulator::update(std::int32_t raw) {
  if (!started_) {
    started_ = true;
    last_ = raw;
    total_ = 0;
    return 0;
  }
  const auto delta = static_cast<std::int32_t>(static_cast<std::uint32_t>(raw) - static_cast<std::uint32_t>(last_));
  last_ = raw;
  total_ += delta;
  return total_;
}

}  // namespace drive
