#pragma once
// Ceres residuals of OMFF-SLAM with analytic Jacobians (internal to slam_rgbd).
//
// Pose parameter block (7 doubles): T_camera_world as [t (3), q (x, y, z, w)], p_camera =
// R p_world + t. Its manifold perturbs t' = t + rho, R' = Exp(phi) R with the tangent
// delta = (rho, phi). The cost functions write d(residual)/d(delta) into the first six columns
// of the 7-column pose Jacobian and zero into the last; PoseManifold::PlusJacobian is [I6; 0],
// so the product Ceres forms is exactly d(residual)/d(delta) (the trick of VINS-Mono's
// PoseLocalParameterization). The Jacobian tests check these six columns numerically through
// PoseManifold::Plus.
//
// Observations are undistorted pixels of an ideal pinhole K.

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace slam::rgbd::internal {

struct Pinhole {
  double fx = 525.0, fy = 525.0, cx = 319.5, cy = 239.5;
};

/// Ambient 7, tangent 6: t' = t + rho, q' = Exp(phi) q.
class PoseManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return 7; }
  int TangentSize() const override { return 6; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;
};

/// T_camera_world <-> the 7-double block.
void pose_to_block(const Eigen::Isometry3d& T_camera_world, double* block);
Eigen::Isometry3d block_to_pose(const double* block);

/// Pixel reprojection of a world point, scaled by sqrt_info (1 / sigma_px). Blocks: pose, point.
class PointResidual final : public ceres::SizedCostFunction<2, 7, 3> {
 public:
  PointResidual(const Pinhole& K, const Eigen::Vector2d& uv_px, double sqrt_info)
      : K_(K), uv_(uv_px), w_(sqrt_info) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Pinhole K_;
  Eigen::Vector2d uv_;
  double w_;
};

/// As PointResidual with the point held fixed (pose-only optimization). Block: pose.
class PointPoseResidual final : public ceres::SizedCostFunction<2, 7> {
 public:
  PointPoseResidual(const Pinhole& K, const Eigen::Vector2d& uv_px, double sqrt_info,
                    const Eigen::Vector3d& p_world)
      : inner_(K, uv_px, sqrt_info), p_world_(p_world) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  PointResidual inner_;
  Eigen::Vector3d p_world_;
};

/// A point seen with depth (ORB-SLAM2's stereo edge, in depth form): [pixel reprojection
/// (2) / sigma_px; (z_camera - depth) / sigma_z]. Blocks: pose, point.
class RgbdPointResidual final : public ceres::SizedCostFunction<3, 7, 3> {
 public:
  RgbdPointResidual(const Pinhole& K, const Eigen::Vector2d& uv_px, double sqrt_info, double depth_m,
                    double sqrt_info_depth)
      : pixel_(K, uv_px, sqrt_info), depth_(depth_m), wz_(sqrt_info_depth) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  PointResidual pixel_;
  double depth_, wz_;
};

/// As RgbdPointResidual with the point fixed. Block: pose.
class RgbdPointPoseResidual final : public ceres::SizedCostFunction<3, 7> {
 public:
  RgbdPointPoseResidual(const Pinhole& K, const Eigen::Vector2d& uv_px, double sqrt_info, double depth_m,
                        double sqrt_info_depth, const Eigen::Vector3d& p_world)
      : inner_(K, uv_px, sqrt_info, depth_m, sqrt_info_depth), p_world_(p_world) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  RgbdPointResidual inner_;
  Eigen::Vector3d p_world_;
};

/// Distances (px) of the two projected endpoints of a 3D segment to the observed infinite 2D
/// line l = (a, b, c), a^2 + b^2 = 1, scaled by sqrt_info. Blocks: pose, endpoints (start, end).
class LineResidual final : public ceres::SizedCostFunction<2, 7, 6> {
 public:
  LineResidual(const Pinhole& K, const Eigen::Vector3d& line_coeffs, double sqrt_info)
      : K_(K), l_(line_coeffs), w_(sqrt_info) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Pinhole K_;
  Eigen::Vector3d l_;
  double w_;
};

/// As LineResidual with the endpoints fixed. Block: pose.
class LinePoseResidual final : public ceres::SizedCostFunction<2, 7> {
 public:
  LinePoseResidual(const Pinhole& K, const Eigen::Vector3d& line_coeffs, double sqrt_info,
                   const Eigen::Vector3d& start_world, const Eigen::Vector3d& end_world);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  LineResidual inner_;
  double endpoints_[6];
};

/// The map plane (n_w, d_w) in the camera, n_c = R n_w, d_c = d_w - n_c . t, against the
/// observed (n_o, d_o): r = L^T [B^T (n_c - n_o); d_c - d_o], with B = planes::tangent_basis(n_o) (the basis of
/// planes::information_minimal) and
/// L L^T the information. Blocks: pose, plane (n (3, on the sphere), d (1)).
class PlaneResidual final : public ceres::SizedCostFunction<3, 7, 4> {
 public:
  PlaneResidual(const Eigen::Vector3d& normal_obs, double offset_obs_m, const Eigen::Matrix3d& information);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::Vector3d n_obs_;
  double d_obs_;
  Eigen::Matrix<double, 3, 2> B_;
  Eigen::Matrix3d sqrt_info_;  // L^T
};

/// As PlaneResidual with the plane fixed. Block: pose.
class PlanePoseResidual final : public ceres::SizedCostFunction<3, 7> {
 public:
  PlanePoseResidual(const Eigen::Vector3d& normal_obs, double offset_obs_m, const Eigen::Matrix3d& information,
                    const Eigen::Vector3d& normal_world, double offset_world_m)
      : inner_(normal_obs, offset_obs_m, information), plane_{normal_world.x(), normal_world.y(), normal_world.z(),
                                                                offset_world_m} {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  PlaneResidual inner_;
  double plane_[4];
};

/// Manhattan rotation residual log(R_camera_manhattan_obs^T R_camera_world R_world_manhattan)
/// (rad), scaled by sqrt_info. Block: pose.
class ManhattanResidual final : public ceres::SizedCostFunction<3, 7> {
 public:
  ManhattanResidual(const Eigen::Matrix3d& R_camera_manhattan_obs, const Eigen::Matrix3d& R_world_manhattan,
                    double sqrt_info)
      : R_cm_obs_(R_camera_manhattan_obs), R_wm_(R_world_manhattan), w_(sqrt_info) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::Matrix3d R_cm_obs_, R_wm_;
  double w_;
};

/// Prior on the pose: L^T [t - t0; log(R R0^T)] with information L L^T (6 x 6). Block: pose.
class PosePriorResidual final : public ceres::SizedCostFunction<6, 7> {
 public:
  PosePriorResidual(const Eigen::Isometry3d& T_camera_world_prior, const Eigen::Matrix<double, 6, 6>& information);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  Eigen::Vector3d t0_;
  Eigen::Matrix3d R0_;
  Eigen::Matrix<double, 6, 6> sqrt_info_;
};

/// Upper-triangular-free square root L^T of an SPD information matrix (L L^T = info), via LLT;
/// falls back to the eigen decomposition (clamping negative eigenvalues to zero).
template <int N>
Eigen::Matrix<double, N, N> sqrt_information(const Eigen::Matrix<double, N, N>& information);

}  // namespace slam::rgbd::internal
