#include "sim/diff_drive.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sim {
namespace {

double approach(double current, double target, double max_step) {
  return current + std::clamp(target - current, -max_step, max_step);
}

}  // namespace

DiffDriveRobot::DiffDriveRobot(const DiffDriveOptions& options) : options_(options) {
  if (!(options.wheel_radius_m > 0.0) || !(options.track_width_m > 0.0) ||
      !(options.max_wheel_speed_radps > 0.0) || !(options.max_wheel_accel_radps2 > 0.0)) {
    throw std::invalid_argument("diff drive: radius, track width and limits must be > 0");
  }
}

void DiffDriveRobot::reset(double x_m, double y_m, double yaw_rad) {
  body_ = BodyState{};
  body_.x_m = x_m;
  body_.y_m = y_m;
  body_.yaw_rad = yaw_rad;
  left_cmd_ = right_cmd_ = left_rate_ = right_rate_ = 0.0;
  left_contact_ = right_contact_ = 0.0;
}

void DiffDriveRobot::set_friction(double mu_left, double mu_right) {
  mu_left_ = std::max(0.0, mu_left);
  mu_right_ = std::max(0.0, mu_right);
}

double DiffDriveRobot::slip_speed_left_mps() const {
  return std::abs(left_contact_ - options_.wheel_radius_m * left_rate_);
}

double DiffDriveRobot::slip_speed_right_mps() const {
  return std::abs(right_contact_ - options_.wheel_radius_m * right_rate_);
}

void DiffDriveRobot::set_wheel_speeds(double left_radps, double right_radps) {
  const double lim = options_.max_wheel_speed_radps;
  left_cmd_ = std::clamp(left_radps, -lim, lim);
  right_cmd_ = std::clamp(right_radps, -lim, lim);
}

Eigen::Vector2d DiffDriveRobot::wheel_rates_for(double v_mps, double omega_radps) const {
  const double half = 0.5 * options_.track_width_m;
  return Eigen::Vector2d(v_mps - omega_radps * half, v_mps + omega_radps * half) /
         options_.wheel_radius_m;
}

void DiffDriveRobot::step(double dt_s) {
  if (!(dt_s > 0.0)) return;
  const double max_dw = options_.max_wheel_accel_radps2 * dt_s;
  const double left_prev = left_rate_, right_prev = right_rate_;
  left_rate_ = approach(left_rate_, left_cmd_, max_dw);
  right_rate_ = approach(right_rate_, right_cmd_, max_dw);
  // Trapezoidal wheel angle: the rate changes linearly within the step.
  left_angle_ += 0.5 * (left_prev + left_rate_) * dt_s;
  right_angle_ += 0.5 * (right_prev + right_rate_) * dt_s;

  // Contact speeds: a forced slip ratio, else the rim speed within the floor's traction limit.
  constexpr double kGravity = 9.81;
  const double r = options_.wheel_radius_m;
  const auto contact = [&](double current, double rate, double forced, double mu) {
    if (forced != 0.0) return (1.0 - forced) * r * rate;
    return approach(current, r * rate, mu * kGravity * dt_s);
  };
  left_contact_ = contact(left_contact_, left_rate_, slip_.left, mu_left_);
  right_contact_ = contact(right_contact_, right_rate_, slip_.right, mu_right_);
  const double v_left = left_contact_;
  const double v_right = right_contact_;
  const double v = 0.5 * (v_left + v_right);
  const double omega = (v_right - v_left) / options_.track_width_m;

  body_.accel_mps2 = (v - body_.v_mps) / dt_s;
  body_.alpha_radps2 = (omega - body_.omega_radps) / dt_s;
  // Exact integration of the unicycle over the step with the mean speed and yaw rate.
  const double v_mean = 0.5 * (v + body_.v_mps);
  const double w_mean = 0.5 * (omega + body_.omega_radps);
  const double dyaw = w_mean * dt_s;
  double dx, dy;
  if (std::abs(dyaw) < 1e-9) {
    dx = v_mean * dt_s * std::cos(body_.yaw_rad + 0.5 * dyaw);
    dy = v_mean * dt_s * std::sin(body_.yaw_rad + 0.5 * dyaw);
  } else {
    const double radius = v_mean / w_mean;
    dx = radius * (std::sin(body_.yaw_rad + dyaw) - std::sin(body_.yaw_rad));
    dy = -radius * (std::cos(body_.yaw_rad + dyaw) - std::cos(body_.yaw_rad));
  }
  body_.x_m += ground_scale_ * dx;
  body_.y_m += ground_scale_ * dy;
  body_.yaw_rad = std::remainder(body_.yaw_rad + dyaw, 2.0 * M_PI);
  body_.v_mps = v;
  body_.omega_radps = omega;
  body_.step_v_mps = v_mean;
  body_.step_omega_radps = w_mean;
}

}  // namespace sim
