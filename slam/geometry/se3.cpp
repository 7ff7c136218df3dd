#include "slam/geometry/se3.hpp"

namespace slam::geometry {

SE3 SE3::from_matrix(const Eigen::Matrix4d& T) {
  return SE3(SO3::from_matrix(T.topLeftCorner<3, 3>()), T.topRightCorner<3, 1>());
}

SE3 SE3::exp(const Vector6d& xi) {
  const Eigen::Vector3d rho = xi.head<3>();
  const Eigen::Vector3d phi = xi.tail<3>();
  return SE3(SO3::exp(phi), SO3::left_jacobian(phi) * rho);
}

Vector6d SE3::log() const {
  const Eigen::Vector3d phi = R_.log();
  Vector6d xi;
  xi.head<3>() = SO3::left_jacobian_inverse(phi) * t_;
  xi.tail<3>() = phi;
  return xi;
}

SE3 SE3::inverse() const {
  const SO3 R_inv = R_.inverse();
  return SE3(R_inv, -(R_inv * t_));
}

Eigen::Matrix4d SE3::matrix() const {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = R_.matrix();
  T.topRightCorner<3, 1>() = t_;
  return T;
}

Matrix6d SE3::adjoint() const {
  const Eigen::Matrix3d R = R_.matrix();
  Matrix6d Ad = Matrix6d::Zero();
  Ad.topLeftCorner<3, 3>() = R;
  Ad.topRightCorner<3, 3>() = hat(t_) * R;
  Ad.bottomRightCorner<3, 3>() = R;
  return Ad;
}

Eigen::Matrix<double, 3, 6> SE3::action_jacobian_right(const Eigen::Vector3d& p) const {
  const Eigen::Matrix3d R = R_.matrix();
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = R;
  J.rightCols<3>() = -R * hat(p);
  return J;
}

Eigen::Matrix<double, 3, 6> SE3::action_jacobian_left(const Eigen::Vector3d& p) const {
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = Eigen::Matrix3d::Identity();
  J.rightCols<3>() = -hat((*this) * p);
  return J;
}

}  // namespace slam::geometry
