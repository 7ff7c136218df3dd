#pragma once
/// @file
/// Rigid transforms SE(3) and similarity transforms Sim(3).
/// Tangent vector ordering is xi = (rho, phi): translation part first, rotation part last
/// (Sophus' convention). Name poses with their frames: T_world_body maps body points to world.

#include <Eigen/Core>

#include "slam/geometry/so3.hpp"

namespace slam::geometry {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// A rigid transform p' = R p + t.
class SE3 {
 public:
  SE3() = default;
  SE3(const SO3& R, const Eigen::Vector3d& t) : R_(R), t_(t) {}
  SE3(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) : R_(q), t_(t) {}
  /// From a 4x4 homogeneous matrix (the rotation block is re-orthonormalized).
  static SE3 from_matrix(const Eigen::Matrix4d& T);

  /// exp(xi) = [exp(phi), Jl(phi) rho].
  static SE3 exp(const Vector6d& xi);
  /// Inverse of exp.
  Vector6d log() const;

  SE3 inverse() const;
  SE3 operator*(const SE3& other) const { return SE3(R_ * other.R_, R_ * other.t_ + t_); }
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return R_ * p + t_; }

  const SO3& so3() const { return R_; }
  Eigen::Matrix3d rotation() const { return R_.matrix(); }
  const Eigen::Vector3d& translation() const { return t_; }
  Eigen::Matrix4d matrix() const;

  /// Adjoint: T * exp(xi) * T^-1 == exp(Ad * xi).
  Matrix6d adjoint() const;

  /// d(T * exp(xi) * p) / d(xi) at xi = 0: [R, -R hat(p)] (3 x 6, right perturbation).
  Eigen::Matrix<double, 3, 6> action_jacobian_right(const Eigen::Vector3d& p) const;
  /// d(exp(xi) * T * p) / d(xi) at xi = 0: [I, -hat(T p)] (3 x 6, left perturbation).
  Eigen::Matrix<double, 3, 6> action_jacobian_left(const Eigen::Vector3d& p) const;

 private:
  SO3 R_;
  Eigen::Vector3d t_ = Eigen::Vector3d::Zero();
};

/// A similarity transform p' = s R p + t (alignment of a trajectory whose scale is unknown).
struct Sim3 {
  double scale = 1.0;
  SO3 rotation;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const {
    return scale * (rotation * p) + translation;
  }
  /// Applied to a pose: rotation composed, position mapped.
  SE3 operator*(const SE3& T) const { return SE3(rotation * T.so3(), (*this) * T.translation()); }
};

}  // namespace slam::geometry
