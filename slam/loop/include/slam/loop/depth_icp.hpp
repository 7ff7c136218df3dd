#pragma once
/// @file
/// Depth geometry for loop closure where point features starve (docs/loop.md, "Depth-geometry
/// loops"): a subsampled, organized depth cloud with normals per keyframe, point-to-plane ICP
/// between two of them, and the conditioning of the constraint ICP found (the smallest
/// eigenvalue of its scaled 6 x 6 Gauss-Newton Hessian): a view of a floor alone, one wall or a
/// corridor leaves directions unconstrained, and such a match must never become a loop.
///
/// Frames: a cloud's points and normals are in its camera frame (x right, y down, z forward,
/// metres). Threads: plain data and pure functions.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"

namespace slam::loop {

struct DepthCloudOptions {
  /// One sample every this many pixels in both directions (640 x 480: 64 x 48 = 3072 cells).
  /// (default: 10 px)
  int grid_step_px = 10;
  /// Depths outside [min, max] count as none (m). (default: 0.2, 4.0 m)
  double min_depth_m = 0.2;
  double max_depth_m = 4.0;
  /// The normal at a sample: the plane fitted to the pixels within this radius of it, every
  /// `normal_stride_px` (7 x 7 by default: the depth noise, 2 mm at 1 m, would tilt a normal
  /// from neighbours a few pixels apart by 10-20 degrees). At least 60% of them must have depth
  /// on the sample's side of any edge, and the patch must be flat (its smallest spread under a
  /// tenth of the next), or the sample is dropped. (default: 6 px, 2 px)
  int normal_radius_px = 6;
  int normal_stride_px = 2;
  /// A patch pixel whose depth differs from the sample's by more than this fraction of it lies
  /// across an edge. (default: 0.05)
  double max_relative_depth_jump = 0.05;
};

/// A keyframe's depth, subsampled on a regular grid of the image: points and unit normals (camera
/// frame, m), facing the camera. Organized: `cell[r * cols + c]` is the index of the sample at
/// pixel (c * step, r * step), or -1 where there is none (no depth, an edge).
struct DepthCloud {
  api::CameraIntrinsics camera;  ///< the depth image's intrinsics (with its distortion)
  int step_px = 1;
  int cols = 0, rows = 0;
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;
  std::vector<std::int32_t> cell;
  /// The cloud's own structure: the smallest eigenvalue of its scaled point-to-plane Hessian
  /// (icp_conditioning() over all its samples). ~0 for a view of one plane; an ICP against this
  /// cloud cannot be better conditioned (up to the change of reference point).
  double structure_eigenvalue = 0.0;

  bool empty() const { return points.empty(); }
  std::size_t size() const { return points.size(); }
  /// Memory held (bytes).
  std::size_t bytes() const;
};

/// Samples `depth` (kDepthU16 with its depth_scale, or kDepthF32 in metres; the camera's size)
/// into a DepthCloud. An empty image, another size or format give an empty cloud (not an error:
/// a keyframe without depth has no geometric cue).
DepthCloud make_depth_cloud(const api::Image& depth, const api::CameraIntrinsics& camera,
                            const DepthCloudOptions& options = {});

struct IcpOptions {
  int max_iterations = 30;  ///< Gauss-Newton iterations at most (default: 30)
  /// Correspondences farther apart than this are not used (m): it shrinks linearly from the
  /// first to the last value over the first `shrink_iterations`, so that an initial guess a few
  /// decimetres off still finds its matches, and the final fit uses close ones only.
  /// (default: 0.3 m to 0.03 m over 10 iterations)
  double max_correspondence_start_m = 0.3;
  double max_correspondence_end_m = 0.03;
  int shrink_iterations = 10;
  /// The nearest target sample is searched within this many grid cells of where the source
  /// point projects. (default: 3)
  int search_radius_cells = 3;
  /// Normals of a correspondence must agree within this angle (rad). (default: 0.5 rad)
  double max_normal_angle_rad = 0.5;
  /// Huber threshold of the point-to-plane residual (m). (default: 0.01 m)
  double huber_m = 0.01;
  /// Converged when an update moves less than this (m, rad) after the correspondence distance
  /// reached its end value. (default: 1e-5)
  double convergence_step = 1e-5;
  /// The Hessian's rotation block is scaled by 1 / this^2 (a rotation of 1 rad counted as a
  /// displacement of this many metres), about the inliers' centroid; 0: the inliers' RMS
  /// distance from it (what a rotation of 1 rad moves them by). (default: 0)
  double rotation_scale_m = 0.0;
};

/// What align_point_to_plane() found.
struct IcpResult {
  bool converged = false;
  int iterations = 0;
  /// The source camera in the target camera's frame.
  Eigen::Isometry3d T_target_source = Eigen::Isometry3d::Identity();
  int inliers = 0;               ///< correspondences within max_correspondence_end_m at the end
  double inlier_fraction = 0.0;  ///< inliers / source samples
  double rmse_m = 0.0;           ///< RMS point-to-plane residual of the inliers (m)
  /// The smallest eigenvalue of the final Hessian over the inliers, scaled (rotation_scale_m)
  /// and divided by the inlier count: 1 would be every point constraining every direction as a
  /// plane facing it does; ~0 means a direction the geometry does not fix.
  double min_eigenvalue = 0.0;
  /// The eigenvector of min_eigenvalue: (rotation, translation), scaled as the Hessian is.
  Eigen::Matrix<double, 6, 1> weakest_direction = Eigen::Matrix<double, 6, 1>::Zero();
};

/// Point-to-plane ICP: moves `source` onto `target`, starting from T_target_source_init
/// (Gauss-Newton on n_t . (T p_s - p_t), projective data association in the target's grid,
/// Huber weights). Either cloud empty: not converged, no inliers.
IcpResult align_point_to_plane(const DepthCloud& source, const DepthCloud& target,
                               const Eigen::Isometry3d& T_target_source_init, const IcpOptions& options = {});

/// The smallest eigenvalue (and its eigenvector) of sum_i J_i^T J_i / n, J_i = [((p_i - c) x
/// n_i)^T / L, n_i^T], c the points' centroid, L = rotation_scale_m (0: the points' RMS distance
/// from c): the conditioning of a point-to-plane constraint over these points and normals. For
/// surfaces at right angles it is about the fraction of the points on the smallest of them.
/// 0 for fewer than 6 points.
double icp_conditioning(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3d>& normals,
                        double rotation_scale_m, Eigen::Matrix<double, 6, 1>* weakest = nullptr);

}  // namespace slam::loop
