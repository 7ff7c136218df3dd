#pragma once
/// @file
/// The wheel odometry as OMFF's motion prior (docs/omff.md, "Wheel prior"): the odometry's poses
/// by time, the body motion between two frames, and its information expressed in the
/// coordinates of the pose optimizer's prior residual (PosePriorResidual).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <deque>
#include <optional>

#include "api/samples.hpp"
#include "slam/rgbd/omff_system.hpp"

namespace slam::rgbd::internal {

using Mat6 = Eigen::Matrix<double, 6, 6>;

/// Planar odometry poses T_odom_body by stamp, kept for `keep_s`; at() interpolates between the
/// two poses around a stamp and extrapolates past the newest by at most `max_extrapolation_s`
/// (frames may be handed over before the wheel sample that follows them).
class OdometryTrack {
 public:
  OdometryTrack(double keep_s, double max_extrapolation_s);
  /// Poses in time order; an older or equal stamp is ignored.
  void push(const api::StampedPose& pose);
  std::optional<Eigen::Isometry3d> at(api::Time t) const;
  bool empty() const { return poses_.empty(); }

 private:
  double keep_s_, max_extrapolation_s_;
  std::deque<api::StampedPose> poses_;
};

/// Information of the body motion `delta_body` (T_body_k-1 -> T_body_k) in the body frame's
/// perturbation coordinates (translation x, y, z, then rotation x, y, z).
Mat6 body_motion_information(const Eigen::Isometry3d& delta_body, const WheelMotionNoise& noise);

/// The same information in the coordinates of PosePriorResidual's error on T_camera_world,
/// e = (t_cw - t_cw_prior, log(R_cw R_cw_prior^T)), for the body perturbed at the prior:
/// T_body_world = exp(xi_body) T_body_world_prior.
Mat6 camera_prior_information(const Mat6& info_body, const Eigen::Isometry3d& T_body_camera,
                              const Eigen::Vector3d& t_cw_prior);

/// An information on the pose block (t_cw, then R_cw perturbed on the left; the pose optimizer's
/// and PosePriorResidual's coordinates) in the camera's own perturbation coordinates xi_c,
/// T_cw = exp(xi_c) T_cw0: A^T H A with A = [[I, -[t_cw]x], [0, I]].
Mat6 camera_frame_information(const Mat6& info_block, const Eigen::Vector3d& t_cw);

}  // namespace slam::rgbd::internal
