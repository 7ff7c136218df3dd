#include "residuals.hpp"

#include "slam/geometry/so3.hpp"
#include "slam/planes/plane.hpp"

namespace slam::rgbd::internal {

using geometry::hat;
using geometry::SO3;
using RowMajor27 = Eigen::Matrix<double, 2, 7, Eigen::RowMajor>;
using RowMajor37 = Eigen::Matrix<double, 3, 7, Eigen::RowMajor>;
using RowMajor67 = Eigen::Matrix<double, 6, 7, Eigen::RowMajor>;

namespace {

Eigen::Quaterniond block_quaternion(const double* x) {
  return Eigen::Quaterniond(x[6], x[3], x[4], x[5]);
}

}  // namespace

void pose_to_block(const Eigen::Isometry3d& T, double* x) {
  const Eigen::Quaterniond q(T.linear());
  x[0] = T.translation().x();
  x[1] = T.translation().y();
  x[2] = T.translation().z();
  x[3] = q.x();
  x[4] = q.y();
  x[5] = q.z();
  x[6] = q.w();
}

Eigen::Isometry3d block_to_pose(const double* x) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = block_quaternion(x).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(x[0], x[1], x[2]);
  return T;
}

bool PoseManifold::Plus(const double* x, const double* delta, double* out) const {
  const Eigen::Vector3d rho(delta[0], delta[1], delta[2]);
  const Eigen::Vector3d phi(delta[3], delta[4], delta[5]);
  const Eigen::Quaterniond q = (SO3::exp(phi).quaternion() * block_quaternion(x)).normalized();
  out[0] = x[0] + rho.x();
  out[1] = x[1] + rho.y();
  out[2] = x[2] + rho.z();
  out[3] = q.x();
  out[4] = q.y();
  out[5] = q.z();
  out[6] = q.w();
  return true;
}

bool PoseManifold::PlusJacobian(const double*, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 7, 6, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  J.topRows<6>().setIdentity();
  return true;
}

bool PoseManifold::Minus(const double* y, const double* x, double* out) const {
  for (int i = 0; i < 3; ++i) out[i] = y[i] - x[i];
  const Eigen::Vector3d phi =
      SO3(block_quaternion(y).normalized() * block_quaternion(x).normalized().conjugate()).log();
  out[3] = phi.x();
  out[4] = phi.y();
  out[5] = phi.z();
  return true;
}

bool PoseManifold::MinusJacobian(const double*, double* jacobian) const {
  Eigen::Map<Eigen::Matrix<double, 6, 7, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  J.leftCols<6>().setIdentity();
  return true;
}

bool PointResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const double* x = parameters[0];
  const Eigen::Matrix3d R = block_quaternion(x).toRotationMatrix();
  const Eigen::Vector3d t(x[0], x[1], x[2]);
  const Eigen::Map<const Eigen::Vector3d> P(parameters[1]);
  const Eigen::Vector3d Rp = R * P;
  const Eigen::Vector3d pc = Rp + t;
  if (pc.z() < 1e-4) {  // behind the camera: contributes nothing (it is an outlier anyway)
    residuals[0] = residuals[1] = 0.0;
    if (jacobians) {
      if (jacobians[0]) Eigen::Map<RowMajor27>(jacobians[0]).setZero();
      if (jacobians[1]) Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>>(jacobians[1]).setZero();
    }
    return true;
  }
  const double iz = 1.0 / pc.z();
  residuals[0] = w_ * (K_.fx * pc.x() * iz + K_.cx - uv_.x());
  residuals[1] = w_ * (K_.fy * pc.y() * iz + K_.cy - uv_.y());
  if (!jacobians) return true;
  Eigen::Matrix<double, 2, 3> Jp;
  Jp << K_.fx * iz, 0.0, -K_.fx * pc.x() * iz * iz, 0.0, K_.fy * iz, -K_.fy * pc.y() * iz * iz;
  Jp *= w_;
  if (jacobians[0]) {
    Eigen::Map<RowMajor27> J(jacobians[0]);
    J.leftCols<3>() = Jp;
    J.block<2, 3>(0, 3) = -Jp * hat(Rp);
    J.col(6).setZero();
  }
  if (jacobians[1]) Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>>{jacobians[1]} = Jp * R;
  return true;
}

bool PointPoseResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const double* params[2] = {parameters[0], p_world_.data()};
  double* jac[2] = {jacobians ? jacobians[0] : nullptr, nullptr};
  return inner_.Evaluate(params, residuals, jacobians ? jac : nullptr);
}

bool RgbdPointResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  double J0[14], J1[6];
  double* jac[2] = {jacobians && jacobians[0] ? J0 : nullptr, jacobians && jacobians[1] ? J1 : nullptr};
  pixel_.Evaluate(parameters, residuals, jacobians ? jac : nullptr);
  const double* x = parameters[0];
  const Eigen::Matrix3d R = block_quaternion(x).toRotationMatrix();
  const Eigen::Map<const Eigen::Vector3d> P(parameters[1]);
  const Eigen::Vector3d Rp = R * P;
  const double z = Rp.z() + x[2];
  residuals[2] = wz_ * (z - depth_);
  if (!jacobians) return true;
  if (jacobians[0]) {
    Eigen::Map<RowMajor37> J(jacobians[0]);
    J.topRows<2>() = Eigen::Map<const RowMajor27>(J0);
    const Eigen::RowVector3d dz(0.0, 0.0, wz_);
    J.block<1, 3>(2, 0) = dz;
    J.block<1, 3>(2, 3) = -dz * hat(Rp);
    J(2, 6) = 0.0;
  }
  if (jacobians[1]) {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> J(jacobians[1]);
    J.topRows<2>() = Eigen::Map<const Eigen::Matrix<double, 2, 3, Eigen::RowMajor>>(J1);
    J.row(2) = wz_ * R.row(2);
  }
  return true;
}

bool RgbdPointPoseResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const double* params[2] = {parameters[0], p_world_.data()};
  double* jac[2] = {jacobians ? jacobians[0] : nullptr, nullptr};
  return inner_.Evaluate(params, residuals, jacobians ? jac : nullptr);
}

bool LineResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const double* x = parameters[0];
  const Eigen::Matrix3d R = block_quaternion(x).toRotationMatrix();
  const Eigen::Vector3d t(x[0], x[1], x[2]);
  Eigen::Map<RowMajor27> Jpose(jacobians && jacobians[0] ? jacobians[0] : nullptr);
  Eigen::Map<Eigen::Matrix<double, 2, 6, Eigen::RowMajor>> Jend(jacobians && jacobians[1] ? jacobians[1] : nullptr);
  const bool want_pose = jacobians && jacobians[0];
  const bool want_end = jacobians && jacobians[1];
  if (want_end) Jend.setZero();
  for (int i = 0; i < 2; ++i) {
    const Eigen::Map<const Eigen::Vector3d> P(parameters[1] + 3 * i);
    const Eigen::Vector3d Rp = R * P;
    const Eigen::Vector3d pc = Rp + t;
    if (pc.z() < 1e-4) {
      residuals[i] = 0.0;
      if (want_pose) Jpose.row(i).setZero();
      continue;
    }
    const double iz = 1.0 / pc.z();
    const double u = K_.fx * pc.x() * iz + K_.cx;
    const double v = K_.fy * pc.y() * iz + K_.cy;
    residuals[i] = w_ * (l_.x() * u + l_.y() * v + l_.z());
    const Eigen::RowVector3d dr_dpc =
        w_ * Eigen::RowVector3d(l_.x() * K_.fx * iz, l_.y() * K_.fy * iz,
                                -(l_.x() * K_.fx * pc.x() + l_.y() * K_.fy * pc.y()) * iz * iz);
    if (want_pose) {
      Jpose.block<1, 3>(i, 0) = dr_dpc;
      Jpose.block<1, 3>(i, 3) = -dr_dpc * hat(Rp);
      Jpose(i, 6) = 0.0;
    }
    if (want_end) Jend.block<1, 3>(i, 3 * i) = dr_dpc * R;
  }
  return true;
}

LinePoseResidual::LinePoseResidual(const Pinhole& K, const Eigen::Vector3d& line_coeffs, double sqrt_info,
                                   const Eigen::Vector3d& start_world, const Eigen::Vector3d& end_world)
    : inner_(K, line_coeffs, sqrt_info),
      endpoints_{start_world.x(), start_world.y(), start_world.z(), end_world.x(), end_world.y(), end_world.z()} {}

bool LinePoseResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const double* params[2] = {parameters[0], endpoints_};
  double* jac[2] = {jacobians ? jacobians[0] : nullptr, nullptr};
  return inner_.Evaluate(params, residuals, jacobians ? jac : nullptr);
}

template <int N>
Eigen::Matrix<double, N, N> sqrt_information(const Eigen::Matrix<double, N, N>& information) {
  Eigen::LLT<Eigen::Matrix<double, N, N>> llt(information);
  if (llt.info() == Eigen::Success) return llt.matrixL().transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> es(information);
  const Eigen::Matrix<double, N, 1> s = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return s.asDiagonal() * es.eigenvectors().transpose();
}
template Eigen::Matrix<double, 3, 3> sqrt_information<3>(const Eigen::Matrix<double, 3, 3>&);
template Eigen::Matrix<double, 6, 6> sqrt_information<6>(const Eigen::Matrix<double, 6, 6>&);

PlaneResidual::PlaneResidual(const Eigen::Vector3d& normal_obs, double offset_obs_m,
                             const Eigen::Matrix3d& information)
    : n_obs_(normal_obs.normalized()),
      d_obs_(offset_obs_m),
      B_(planes::tangent_basis(n_obs_)),
      sqrt_info_(sqrt_information<3>(information)) {}

bool PlaneResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const double* x = parameters[0];
  const Eigen::Matrix3d R = block_quaternion(x).toRotationMatrix();
  const Eigen::Vector3d t(x[0], x[1], x[2]);
  const Eigen::Map<const Eigen::Vector3d> n_w(parameters[1]);
  const double d_w = parameters[1][3];
  const Eigen::Vector3d n_c = R * n_w;
  const double d_c = d_w - n_c.dot(t);
  Eigen::Vector3d e;
  e.head<2>() = B_.transpose() * (n_c - n_obs_);
  e.z() = d_c - d_obs_;
  Eigen::Map<Eigen::Vector3d>{residuals} = sqrt_info_ * e;
  if (!jacobians) return true;
  if (jacobians[0]) {
    Eigen::Matrix<double, 3, 6> De = Eigen::Matrix<double, 3, 6>::Zero();
    De.block<1, 3>(2, 0) = -n_c.transpose();
    De.block<2, 3>(0, 3) = -B_.transpose() * hat(n_c);
    De.block<1, 3>(2, 3) = -n_c.cross(t).transpose();
    Eigen::Map<RowMajor37> J(jacobians[0]);
    J.leftCols<6>() = sqrt_info_ * De;
    J.col(6).setZero();
  }
  if (jacobians[1]) {
    Eigen::Matrix<double, 3, 4> De = Eigen::Matrix<double, 3, 4>::Zero();
    De.block<2, 3>(0, 0) = B_.transpose() * R;
    De.block<1, 3>(2, 0) = -t.transpose() * R;
    De(2, 3) = 1.0;
    Eigen::Map<Eigen::Matrix<double, 3, 4, Eigen::RowMajor>>{jacobians[1]} = sqrt_info_ * De;
  }
  return true;
}

bool PlanePoseResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const double* params[2] = {parameters[0], plane_};
  double* jac[2] = {jacobians ? jacobians[0] : nullptr, nullptr};
  return inner_.Evaluate(params, residuals, jacobians ? jac : nullptr);
}

bool ManhattanResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Matrix3d R = block_quaternion(parameters[0]).toRotationMatrix();
  const Eigen::Vector3d e = SO3::from_matrix(R_cm_obs_.transpose() * R * R_wm_).log();
  Eigen::Map<Eigen::Vector3d>{residuals} = w_ * e;
  if (jacobians && jacobians[0]) {
    Eigen::Map<RowMajor37> J(jacobians[0]);
    J.setZero();
    J.block<3, 3>(0, 3) = w_ * SO3::left_jacobian_inverse(e) * R_cm_obs_.transpose();
  }
  return true;
}

PosePriorResidual::PosePriorResidual(const Eigen::Isometry3d& T, const Eigen::Matrix<double, 6, 6>& information)
    : t0_(T.translation()), R0_(T.linear()), sqrt_info_(sqrt_information<6>(information)) {}

bool PosePriorResidual::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const double* x = parameters[0];
  const Eigen::Matrix3d R = block_quaternion(x).toRotationMatrix();
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = Eigen::Vector3d(x[0], x[1], x[2]) - t0_;
  e.tail<3>() = SO3::from_matrix(R * R0_.transpose()).log();
  Eigen::Map<Eigen::Matrix<double, 6, 1>>{residuals} = sqrt_info_ * e;
  if (jacobians && jacobians[0]) {
    Eigen::Matrix<double, 6, 6> De = Eigen::Matrix<double, 6, 6>::Zero();
    De.topLeftCorner<3, 3>().setIdentity();
    De.bottomRightCorner<3, 3>() = SO3::left_jacobian_inverse(e.tail<3>());
    Eigen::Map<RowMajor67> J(jacobians[0]);
    J.leftCols<6>() = sqrt_info_ * De;
    J.col(6).setZero();
  }
  return true;
}

}  // namespace slam::rgbd::internal
