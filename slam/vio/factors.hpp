#pragma once
// Internal: the Ceres side of the sliding window. Parameter blocks:
//   pose[7]        T_world_imu: p (m), q (x, y, z, w); tangent (dp, dtheta), rotation on the right
//   speed_bias[9]  v_world_imu (m/s), gyro bias (rad/s), accel bias (m/s^2)
//   inv_depth[1]   inverse depth (1/m) of a point along its ray in its anchor camera
// Residuals are whitened (multiplied by the square root of their information).

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <vector>

#include "slam/vio/preintegration.hpp"

namespace slam::vio::internal {

constexpr int kPoseSize = 7;
constexpr int kPoseTangent = 6;
constexpr int kSpeedBiasSize = 9;

/// p + dp, q * Exp(dtheta); Minus is its inverse (Log).
class PoseManifold final : public ceres::Manifold {
 public:
  int AmbientSize() const override { return kPoseSize; }
  int TangentSize() const override { return kPoseTangent; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override;
  bool PlusJacobian(const double* x, double* jacobian) const override;
  bool Minus(const double* y, const double* x, double* y_minus_x) const override;
  bool MinusJacobian(const double* x, double* jacobian) const override;
};

/// World gravity (m/s^2), z up.
inline Eigen::Vector3d gravity_world() { return Eigen::Vector3d(0.0, 0.0, -9.81); }

/// The 15-dim preintegration residual (r_R, r_v, r_p, r_bg, r_ba) between frames i and j.
/// Blocks: pose_i, speed_bias_i, pose_j, speed_bias_j. The preintegration must outlive it.
ceres::CostFunction* make_imu_factor(const ImuPreintegration* preintegration);

/// The body velocity the wheels measure, in the IMU frame, vs the state's R^T v (3 residuals).
/// sigma_mps: (forward, lateral, vertical) standard deviations in the IMU frame; weight = phi_k
/// multiplies the information (the paper's Eq. 10). Blocks: pose, speed_bias.
ceres::CostFunction* make_encoder_velocity_factor(const Eigen::Vector3d& v_imu_mps,
                                                  const Eigen::Vector3d& sigma_mps, double weight);

/// The wheels' turn rate against the gyro: 1 residual, n^T (gyro_mean - bg - omega_wheels) / sigma
/// times sqrt(weight), n the body's z axis in the IMU frame (the wheels turn about it alone);
/// block: the frame's speed-bias. gyro_mean: the mean reading over the interval omega_wheels
/// covers.
ceres::CostFunction* make_wheel_turn_rate_factor(const Eigen::Vector3d& gyro_mean_radps,
                                                 const Eigen::Vector3d& omega_wheels_imu_radps,
                                                 const Eigen::Vector3d& body_up_imu, double sigma_radps, double weight);

/// A prior on a frame's gyro bias: 3 residuals (bg - bg0) / sigma; block: the speed-bias.
ceres::CostFunction* make_gyro_bias_prior_factor(const Eigen::Vector3d& bg0_radps, double sigma_radps);

/// A prior on a frame's accelerometer bias: 3 residuals (ba - ba0) / sigma; block: the speed-bias.
ceres::CostFunction* make_accel_bias_prior_factor(const Eigen::Vector3d& ba0_mps2, double sigma_mps2);

/// The IMU position increment from wheel preintegration, in frame i's IMU frame, vs
/// R_i^T (p_j - p_i) (3 residuals); information times weight (phi_k). Blocks: pose_i, pose_j.
ceres::CostFunction* make_encoder_increment_factor(const Eigen::Vector3d& dp_imu_i_m,
                                                   const Eigen::Vector3d& sigma_m, double weight);

/// Reprojection of a point anchored in camera i (normalized coordinates uv_i, inverse depth) into
/// camera j (observed at normalized uv_j); whitened by focal_px / sigma_px. Blocks: pose_i,
/// pose_j, inv_depth. T_imu_camera is the camera's extrinsic in the IMU frame.
ceres::CostFunction* make_reprojection_factor(const Eigen::Vector2d& uv_i, const Eigen::Vector2d& uv_j,
                                              const Eigen::Isometry3d& T_imu_camera, double sqrt_info);

/// A linear prior on a set of parameter blocks, r = r0 + J * (x [-] x0), as marginalization
/// leaves it. Blocks with a manifold (pose) use its Minus; the others are Euclidean.
struct PriorInfo {
  std::vector<double*> blocks;         ///< the parameter blocks the prior ties
  std::vector<int> ambient_sizes;      ///< their sizes
  std::vector<int> tangent_sizes;      ///< their tangent sizes
  std::vector<bool> is_pose;           ///< PoseManifold blocks
  std::vector<std::vector<double>> x0; ///< linearization point
  Eigen::MatrixXd J;                   ///< rows x sum(tangent_sizes)
  Eigen::VectorXd r0;
};

class PriorFactor final : public ceres::CostFunction {
 public:
  explicit PriorFactor(std::shared_ptr<const PriorInfo> info);
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override;

 private:
  std::shared_ptr<const PriorInfo> info_;
};

/// One residual block as marginalization sees it.
struct ResidualBlock {
  const ceres::CostFunction* cost = nullptr;
  const ceres::LossFunction* loss = nullptr;  ///< may be null
  std::vector<double*> blocks;
};

/// Linearizes the residual blocks at the current values of their parameters, eliminates the
/// blocks in `drop` by Schur complement and returns the prior on the remaining ones (null when
/// nothing remains). `manifold_of` gives each block's manifold (null: Euclidean).
std::shared_ptr<PriorInfo> marginalize(const std::vector<ResidualBlock>& residuals,
                                       const std::vector<double*>& drop,
                                       const std::function<const ceres::Manifold*(double*)>& manifold_of);

}  // namespace slam::vio::internal
