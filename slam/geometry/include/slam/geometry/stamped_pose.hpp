#pragma once
/// @file
/// Conversions between api::StampedPose (translation + x y z w quaternion, as files and the API
/// carry poses) and Eigen::Isometry3d (as the estimators compute them).

#include <Eigen/Geometry>

#include "api/samples.hpp"

namespace slam::geometry {

/// T as a stamped pose at `t`.
inline api::StampedPose to_stamped_pose(api::Time t, const Eigen::Isometry3d& T) {
  api::StampedPose p;
  p.t = t;
  p.p = T.translation();
  const Eigen::Quaterniond q(T.linear());
  p.q_xyzw = Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
  return p;
}

/// The pose as an isometry (the quaternion normalized first).
inline Eigen::Isometry3d to_isometry(const api::StampedPose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(p.q_xyzw[3], p.q_xyzw[0], p.q_xyzw[1], p.q_xyzw[2]).normalized().toRotationMatrix();
  T.translation() = p.p;
  return T;
}

}  // namespace slam::geometry
