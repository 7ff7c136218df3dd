#include "sim/path.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace sim {

ReferencePath::ReferencePath(std::vector<PlanarPose> poses, double half_window_s)
    : poses_(std::move(poses)), half_window_s_(half_window_s) {
  if (poses_.size() < 3) throw std::invalid_argument("path: need at least 3 poses");
  if (!(half_window_s > 0.0)) throw std::invalid_argument("path: smoothing window must be > 0");
  for (std::size_t i = 1; i < poses_.size(); ++i) {
    if (!(poses_[i].t_s > poses_[i - 1].t_s)) {
      throw std::invalid_argument("path: stamps must increase (pose " + std::to_string(i) + ")");
    }
    // Unwrap yaw so the fit sees a continuous angle.
    poses_[i].yaw_rad = poses_[i - 1].yaw_rad +
                        std::remainder(poses_[i].yaw_rad - poses_[i - 1].yaw_rad, 2.0 * M_PI);
  }
}

ReferencePath ReferencePath::from_stamped(const std::vector<api::StampedPose>& stamped,
                                          double half_window_s) {
  if (stamped.empty()) throw std::invalid_argument("path: no poses");
  std::vector<PlanarPose> poses;
  poses.reserve(stamped.size());
  for (const auto& p : stamped) {
    const Eigen::Quaterniond q(p.q_xyzw[3], p.q_xyzw[0], p.q_xyzw[1], p.q_xyzw[2]);
    const Eigen::Vector3d x_axis = q * Eigen::Vector3d::UnitX();
    poses.push_back({api::seconds_between(p.t, stamped.front().t), p.p.x(), p.p.y(),
                     std::atan2(x_axis.y(), x_axis.x())});
  }
  return ReferencePath(std::move(poses), half_window_s);
}

PathReference ReferencePath::at(double t_s) const {
  t_s = std::clamp(t_s, 0.0, duration_s());
  const auto by_time = [](const PlanarPose& p, double t) { return p.t_s < t; };
  auto lo = std::lower_bound(poses_.begin(), poses_.end(), t_s - half_window_s_, by_time);
  auto hi = std::lower_bound(poses_.begin(), poses_.end(), t_s + half_window_s_, by_time);
  // Keep at least 5 samples for a well-posed quadratic fit near sparse parts and the ends.
  while (std::distance(lo, hi) < 5) {
    if (lo != poses_.begin()) --lo;
    if (hi != poses_.end()) ++hi;
    if (lo == poses_.begin() && hi == poses_.end()) break;
  }
  // Weighted least squares of x, y, yaw ~ c0 + c1 tau + c2 tau^2 with tricube weights.
  const double h = std::max(half_window_s_, std::max(std::abs(lo->t_s - t_s),
                                                     std::abs(std::prev(hi)->t_s - t_s)) * 1.01);
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d B = Eigen::Matrix3d::Zero();  // columns: x, y, yaw
  for (auto it = lo; it != hi; ++it) {
    const double tau = it->t_s - t_s;
    const double u = std::abs(tau) / h;
    const double w = std::pow(1.0 - u * u * u, 3);
    const Eigen::Vector3d phi(1.0, tau, tau * tau);
    A += w * phi * phi.transpose();
    B += w * phi * Eigen::RowVector3d(it->x_m, it->y_m, it->yaw_rad);
  }
  const Eigen::Matrix3d C = A.ldlt().solve(B);
  PathReference r;
  r.x_m = C(0, 0);
  r.y_m = C(0, 1);
  r.yaw_rad = C(0, 2);
  const double c = std::cos(r.yaw_rad), s = std::sin(r.yaw_rad);
  r.v_mps = C(1, 0) * c + C(1, 1) * s;
  r.omega_radps = C(1, 2);
  return r;
}

std::string FeasibilityReport::summary() const {
  if (feasible) return "path is within the robot's limits";
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "path exceeds the robot's limits at %d checkpoints, first at t=%.2f s "
                "(worst wheel speed %.2f rad/s, worst wheel acceleration %.2f rad/s^2)",
                violations, first_violation_t_s, worst_wheel_speed_radps, worst_wheel_accel_radps2);
  return buf;
}

FeasibilityReport check_feasibility(const ReferencePath& path, const DiffDriveOptions& robot) {
  const DiffDriveRobot kin(robot);
  FeasibilityReport report;
  // Speeds every 10 ms; accelerations as differences over 100 ms, which is what the wheels
  // must follow (the path is smoothed over +-0.25 s anyway, finer differences only see noise).
  constexpr double dt = 0.01;
  constexpr int kAccelSteps = 10;
  std::vector<Eigen::Vector2d> rates;
  for (double t = 0.0; t <= path.duration_s(); t += dt) {
    const PathReference ref = path.at(t);
    rates.push_back(kin.wheel_rates_for(ref.v_mps, ref.omega_radps));
  }
  for (std::size_t i = 0; i < rates.size(); ++i) {
    const double speed = rates[i].cwiseAbs().maxCoeff();
    // The robot starts at rest: before the path's start its wheel rates are zero.
    const Eigen::Vector2d before = i >= kAccelSteps ? rates[i - kAccelSteps] : Eigen::Vector2d::Zero();
    const double span = (i >= kAccelSteps ? kAccelSteps : static_cast<double>(i + 1)) * dt;
    const double accel = (rates[i] - before).cwiseAbs().maxCoeff() / span;
    report.worst_wheel_speed_radps = std::max(report.worst_wheel_speed_radps, speed);
    report.worst_wheel_accel_radps2 = std::max(report.worst_wheel_accel_radps2, accel);
    if (speed > robot.max_wheel_speed_radps || accel > robot.max_wheel_accel_radps2) {
      if (report.feasible) report.first_violation_t_s = static_cast<double>(i) * dt;
      report.feasible = false;
      ++report.violations;
    }
  }
  return report;
}

PathFollower::PathFollower(const ReferencePath& path, const DiffDriveOptions& robot,
                           const PathFollowerOptions& options)
    : path_(path), kinematics_(robot), options_(options) {}

Eigen::Vector2d PathFollower::command(double t_s, const BodyState& body) const {
  const PathReference ref = path_.at(t_s);
  const double c = std::cos(body.yaw_rad), s = std::sin(body.yaw_rad);
  const double dx = ref.x_m - body.x_m, dy = ref.y_m - body.y_m;
  const double e_x = c * dx + s * dy;
  const double e_y = -s * dx + c * dy;
  const double e_theta = std::remainder(ref.yaw_rad - body.yaw_rad, 2.0 * M_PI);
  const double v = ref.v_mps * std::cos(e_theta) + options_.k_x * e_x;
  const double omega = ref.omega_radps +
                       ref.v_mps * (options_.k_y * e_y + options_.k_theta * std::sin(e_theta));
  return kinematics_.wheel_rates_for(v, omega);
}

}  // namespace sim
