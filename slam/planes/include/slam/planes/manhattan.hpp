#pragma once
/// @file
/// The Manhattan frame: three mutually orthogonal dominant directions of a scene, from 3D line
/// directions and plane normals in the camera frame (paper section 3.1: the axes are found from
/// lines and planes, then made exactly orthogonal by SVD).
/// Method: mean-shift on the sphere (antipodal points identified) finds the modes of the
/// weighted directions; every pair of near-orthogonal modes proposes a frame (the third axis is
/// their cross product); the frame with the largest inlier weight wins; then, for a few rounds,
/// inliers are re-assigned to their nearest axis and R = U V^T of the SVD of
/// sum_i w_i d_i e_k(i)^T (signs aligned, det fixed to +1) gives the orthogonal frame.

#include <Eigen/Core>
#include <array>
#include <optional>
#include <span>
#include <vector>

#include "slam/planes/plane.hpp"

namespace slam::planes {

/// A direction with a weight. The sign of `direction` is irrelevant (lines and normals are axes).
struct WeightedDirection {
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();  ///< unit (normalized if it is not)
  double weight = 1.0;  ///< > 0; e.g. line length (m) or sqrt(plane inliers)
};

/// Options of estimate_manhattan_frame().
struct ManhattanOptions {
  /// A direction supports an axis when its angle to it is below this (rad) (default 6 deg).
  double inlier_angle_rad = 0.10471975511965977;
  /// Mean-shift kernel half-width (rad) (default 8 deg).
  double mean_shift_bandwidth_rad = 0.13962634015954636;
  /// Two modes are near-orthogonal when |angle - 90 deg| is below this (rad) (default 10 deg).
  double orthogonality_tolerance_rad = 0.17453292519943295;
  /// An axis counts as supported when at least this many directions support it (default 2) ...
  int min_axis_support = 2;
  /// ... and their weights sum to at least this (default 0: no weight condition).
  double min_axis_weight = 0.0;
  /// Rounds of re-assignment + SVD after the initial choice (default 3).
  int refine_rounds = 3;
};

/// A Manhattan frame: its columns are the three dominant directions in the camera frame.
struct ManhattanFrame {
  /// Rotation whose columns are the Manhattan axes x_M, y_M, z_M in camera coordinates
  /// (det +1). Axis order: the axis with most support weight first.
  Eigen::Matrix3d R_camera_manhattan = Eigen::Matrix3d::Identity();
  std::array<int, 3> support_count{};      ///< directions assigned to each axis
  std::array<double, 3> support_weight{};  ///< their summed weights
  /// Weighted RMS angle between the inlier directions and their axis (rad).
  double residual_rad = 0.0;
  /// Axes with enough support (2 or 3); with 2 the third is their cross product.
  int supported_axes = 0;
  int line_inliers = 0;   ///< inliers among the line directions
  int plane_inliers = 0;  ///< inliers among the plane normals
};

/// The Manhattan frame of line directions and plane normals (both in the camera frame), or
/// nullopt when fewer than two orthogonal directions are supported. Deterministic.
std::optional<ManhattanFrame> estimate_manhattan_frame(
    std::span<const WeightedDirection> line_directions,
    std::span<const WeightedDirection> plane_normals, const ManhattanOptions& options = {});

/// Plane normals as weighted directions, weight sqrt(inlier_count) (each plane's normal is far
/// better determined than a single line's direction).
std::vector<WeightedDirection> plane_normal_directions(std::span<const Plane> planes);

/// Of the 24 rotations R_new * P (P a signed permutation with det +1, i.e. every relabelling of
/// the axes), the one closest to R_reference (smallest rotation angle between them). Use it to
/// give a new Manhattan frame the axis labels of a previous one before forming a residual.
Eigen::Matrix3d closest_axis_relabelling(const Eigen::Matrix3d& R_new,
                                         const Eigen::Matrix3d& R_reference);

/// As closest_axis_relabelling(), on a whole ManhattanFrame (support figures permuted along).
ManhattanFrame align_to_reference(const ManhattanFrame& frame,
                                  const Eigen::Matrix3d& R_camera_manhattan_reference);

/// Rotation angle between two rotations (rad, in [0, pi]).
double rotation_angle_rad(const Eigen::Matrix3d& R_a, const Eigen::Matrix3d& R_b);

}  // namespace slam::planes
