#pragma once
/// @file
/// The rotation group SO(3) with its exponential map and Jacobians.
/// Conventions: tangent vectors are rotation vectors phi (rad); perturbations are on the right
/// unless a name says left: R * exp(phi) ("right"), exp(phi) * R ("left").

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace slam::geometry {

/// Skew-symmetric matrix of w: hat(w) * v == w.cross(v).
Eigen::Matrix3d hat(const Eigen::Vector3d& w);
/// Inverse of hat for a skew-symmetric matrix (takes the antisymmetric part of any matrix).
Eigen::Vector3d vee(const Eigen::Matrix3d& W);

/// A rotation, stored as a unit quaternion.
class SO3 {
 public:
  SO3() = default;
  /// From a quaternion; normalizes it.
  explicit SO3(const Eigen::Quaterniond& q);
  /// From a rotation matrix; the nearest rotation is taken when it is not exactly orthonormal.
  static SO3 from_matrix(const Eigen::Matrix3d& R);

  /// exp: rotation vector (rad) -> rotation. Exact, with a series near zero.
  static SO3 exp(const Eigen::Vector3d& phi);
  /// log: rotation -> rotation vector with norm in [0, pi].
  Eigen::Vector3d log() const;

  SO3 inverse() const { return SO3(q_.conjugate(), kNormalized); }
  SO3 operator*(const SO3& other) const { return SO3(q_ * other.q_, kNormalized); }
  Eigen::Vector3d operator*(const Eigen::Vector3d& v) const { return q_ * v; }

  Eigen::Matrix3d matrix() const { return q_.toRotationMatrix(); }
  const Eigen::Quaterniond& quaternion() const { return q_; }
  /// Adjoint: R * exp(phi) * R^-1 == exp(Ad * phi). For SO(3) it is the matrix itself.
  Eigen::Matrix3d adjoint() const { return matrix(); }

  /// Right Jacobian Jr(phi): exp(phi + d) ~= exp(phi) * exp(Jr(phi) d).
  static Eigen::Matrix3d right_jacobian(const Eigen::Vector3d& phi);
  /// Jr(phi)^-1: log(exp(phi) * exp(d)) ~= phi + Jr^-1(phi) d.
  static Eigen::Matrix3d right_jacobian_inverse(const Eigen::Vector3d& phi);
  /// Left Jacobian Jl(phi) = Jr(-phi): exp(phi + d) ~= exp(Jl(phi) d) * exp(phi).
  static Eigen::Matrix3d left_jacobian(const Eigen::Vector3d& phi);
  /// Jl(phi)^-1.
  static Eigen::Matrix3d left_jacobian_inverse(const Eigen::Vector3d& phi);

 private:
  struct NormalizedTag {};
  static constexpr NormalizedTag kNormalized{};
  SO3(const Eigen::Quaterniond& q, NormalizedTag) : q_(q) {}

  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();
};

}  // namespace slam::geometry
