#pragma once
/// @file
/// Pose-only optimization of one frame against matched landmarks (OMFF-SLAM's tracking step,
/// the paper's Eq. 4): point reprojection, line endpoint-to-line distances, plane normal/offset
/// residuals and, when a Manhattan frame is seen, a rotation residual against it, with Huber
/// kernels and per-type information, solved by Ceres Levenberg-Marquardt in rounds with outlier
/// rejection between them (ORB-SLAM2's Optimizer::PoseOptimization: 4 rounds of 10 iterations,
/// chi-square thresholds, no robust kernel in the last round). Observations are undistorted
/// pixels of an ideal pinhole.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <vector>

namespace slam::rgbd {

/// Pinhole intrinsics of the (undistorted) observations (px).
struct PinholeIntrinsics {
  double fx = 525.0, fy = 525.0, cx = 319.5, cy = 239.5;
};

/// A map point matched to a keypoint.
struct PointMatch {
  Eigen::Vector3d p_world_m = Eigen::Vector3d::Zero();
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();  ///< the keypoint (undistorted px)
  double sigma_px = 1.0;                            ///< its standard deviation (px), per octave
  /// Measured depth of the keypoint (m) and its standard deviation (m); 0: no depth term.
  double depth_m = 0.0;
  double depth_sigma_m = 0.0;
};

/// A map line (3D endpoints) matched to an observed 2D segment.
struct LineMatch {
  Eigen::Vector3d start_world_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d end_world_m = Eigen::Vector3d::Zero();
  /// Observed infinite line (a, b, c), a^2 + b^2 = 1, in undistorted px.
  Eigen::Vector3d coeffs = Eigen::Vector3d::UnitZ();
  double sigma_px = 1.0;  ///< standard deviation of an endpoint's distance to the line (px)
};

/// A map plane (world) matched to a plane observed in the camera (both n . x + d = 0).
struct PlaneMatch {
  Eigen::Vector3d normal_world = Eigen::Vector3d::UnitZ();
  double offset_world_m = 0.0;
  Eigen::Vector3d normal_camera = Eigen::Vector3d::UnitZ();
  double offset_camera_m = 0.0;
  /// Information of [B^T (n_predicted - n_observed); d_predicted - d_observed] (3 x 3).
  Eigen::Matrix3d information = Eigen::Matrix3d::Identity();
};

/// The Manhattan frame seen in the frame and the map's Manhattan frame in world.
struct ManhattanMatch {
  Eigen::Matrix3d R_camera_manhattan = Eigen::Matrix3d::Identity();  ///< observed, axes relabelled
  Eigen::Matrix3d R_world_manhattan = Eigen::Matrix3d::Identity();
  double sigma_rad = 0.02;  ///< standard deviation of each rotation component (rad)
};

/// A Gaussian prior on T_camera_world: information over (translation (m), rotation (rad)).
struct PosePrior {
  Eigen::Isometry3d T_camera_world = Eigen::Isometry3d::Identity();
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Identity();
};

struct PoseProblem {
  PinholeIntrinsics camera;
  std::vector<PointMatch> points;
  std::vector<LineMatch> lines;
  std::vector<PlaneMatch> planes;
  std::optional<ManhattanMatch> manhattan;
  std::optional<PosePrior> prior;
};

struct PoseOptimizerOptions {
  int rounds = 4;                ///< optimization + outlier classification rounds (default: 4)
  int iterations_per_round = 10;  ///< LM iterations per round (default: 10)
  double chi2_point = 5.991;      ///< 2 dof, 95% (default: 5.991, as ORB-SLAM2)
  double chi2_point_depth = 7.815;  ///< a point with depth, 3 dof (default: 7.815, as ORB-SLAM2)
  double chi2_line = 5.991;       ///< the two endpoint distances, 2 dof (default: 5.991)
  double chi2_plane = 7.815;      ///< 3 dof, 95% (default: 7.815)
  double chi2_manhattan = 7.815;  ///< 3 dof (default: 7.815)
  /// Drop the robust kernels in the last round (ORB-SLAM2 does). (default: true)
  bool plain_last_round = true;
};

struct PoseResult {
  Eigen::Isometry3d T_camera_world = Eigen::Isometry3d::Identity();
  std::vector<bool> point_inlier, line_inlier, plane_inlier;  ///< index-aligned with the problem
  bool manhattan_inlier = false;
  int point_inliers = 0, line_inliers = 0, plane_inliers = 0;
  /// J^T W J of the inlier visual terms (no prior) at the solution, over the tangent
  /// (translation (m), rotation (rad)) of T_camera_world: its small eigenvalues tell which
  /// directions the observations leave unconstrained.
  Eigen::Matrix<double, 6, 6> visual_information = Eigen::Matrix<double, 6, 6>::Zero();
  bool converged = false;  ///< the last round's solver reported a usable solution
};

/// Optimizes T_camera_world from `initial_T_camera_world`. Never throws for degenerate input
/// (no observations: the initial pose, or the prior's, is returned with converged = false).
PoseResult optimize_pose(const PoseProblem& problem, const Eigen::Isometry3d& initial_T_camera_world,
                         const PoseOptimizerOptions& options = {});

}  // namespace slam::rgbd
