#include "wheel_prior.hpp"

#include <algorithm>
#include <cmath>

#include "slam/geometry/so3.hpp"
#include "slam/geometry/stamped_pose.hpp"

namespace slam::rgbd::internal {
namespace {

using geometry::hat;
using geometry::to_isometry;

// a + s (b - a) on translation and rotation (slerp); s may exceed 1 (extrapolation).
Eigen::Isometry3d blend(const api::StampedPose& a, const api::StampedPose& b, double s) {
  const Eigen::Isometry3d Ta = to_isometry(a), Tb = to_isometry(b);
  const Eigen::AngleAxisd d(Ta.linear().transpose() * Tb.linear());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Ta.linear() * Eigen::AngleAxisd(s * d.angle(), d.axis()).toRotationMatrix();
  T.translation() = Ta.translation() + s * (Tb.translation() - Ta.translation());
  return T;
}

}  // namespace

OdometryTrack::OdometryTrack(double keep_s, double max_extrapolation_s)
    : keep_s_(keep_s), max_extrapolation_s_(max_extrapolation_s) {}

void OdometryTrack::push(const api::StampedPose& pose) {
  if (!poses_.empty() && pose.t <= poses_.back().t) return;
  poses_.push_back(pose);
  while (poses_.size() > 2 && api::seconds_between(pose.t, poses_.front().t) > keep_s_) poses_.pop_front();
}

std::optional<Eigen::Isometry3d> OdometryTrack::at(api::Time t) const {
  if (poses_.empty() || t < poses_.front().t) return std::nullopt;
  const api::StampedPose& last = poses_.back();
  if (t >= last.t) {
    const double ahead = api::seconds_between(t, last.t);
    if (ahead > max_extrapolation_s_) return std::nullopt;  // the wheels have gone quiet
    if (ahead == 0.0 || poses_.size() < 2) return to_isometry(last);
    const api::StampedPose& before = poses_[poses_.size() - 2];
    return blend(before, last, 1.0 + ahead / api::seconds_between(last.t, before.t));
  }
  const auto it = std::upper_bound(poses_.begin(), poses_.end(), t,
                                   [](api::Time x, const api::StampedPose& p) { return x < p.t; });
  const api::StampedPose& b = *it;
  const api::StampedPose& a = *(it - 1);
  return blend(a, b, api::seconds_between(t, a.t) / api::seconds_between(b.t, a.t));
}

Mat6 body_motion_information(const Eigen::Isometry3d& delta, const WheelMotionNoise& n) {
  const double dist = delta.translation().head<2>().norm();
  const double turn = std::abs(Eigen::AngleAxisd(delta.linear()).angle());
  Eigen::Matrix<double, 6, 1> sigma;
  sigma << n.forward_m + n.forward_per_m * dist, n.lateral_m + n.lateral_per_m * dist, n.vertical_m, n.tilt_rad,
      n.tilt_rad, n.yaw_rad + n.yaw_per_rad * turn;
  return sigma.cwiseInverse().cwiseAbs2().asDiagonal();
}

Mat6 camera_prior_information(const Mat6& info_body, const Eigen::Isometry3d& T_body_camera,
                              const Eigen::Vector3d& t_cw_prior) {
  // Camera-frame perturbation T_cw = exp(xi_c) T_cw_prior: e = A xi_c, A = [[I, -[t]x], [0, I]];
  // the body's: xi_b = Ad(T_body_camera) xi_c. Hence xi_b = Ad A^-1 e.
  const Eigen::Matrix3d R = T_body_camera.linear();
  Mat6 Ad = Mat6::Zero();
  Ad.topLeftCorner<3, 3>() = R;
  Ad.topRightCorner<3, 3>() = hat(T_body_camera.translation()) * R;
  Ad.bottomRightCorner<3, 3>() = R;
  Mat6 A_inv = Mat6::Identity();
  A_inv.topRightCorner<3, 3>() = hat(t_cw_prior);
  const Mat6 M = Ad * A_inv;
  return M.transpose() * info_body * M;
}

Mat6 camera_frame_information(const Mat6& info_block, const Eigen::Vector3d& t_cw) {
  Mat6 A = Mat6::Identity();
  A.topRightCorner<3, 3>() = -hat(t_cw);
  return A.transpose() * info_block * A;
}

}  // namespace slam::rgbd::internal
