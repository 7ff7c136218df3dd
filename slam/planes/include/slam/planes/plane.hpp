#pragma once
/// @file
/// A plane seen in one camera frame (Hesse form n . p + d = 0) and the helpers the tracker needs
/// to match planes between frames: angle between normals, offset distance, 3D overlap, and the
/// transformation of a plane (and of its covariance) by an SE3.

#include <Eigen/Core>

#include "slam/geometry/se3.hpp"

namespace slam::planes {

/// A plane in Hesse normal form, n . p + d = 0, in the frame it was observed in (for a plane
/// from PlaneExtractor: the camera frame, z forward, metres).
struct Plane {
  /// Unit normal; for an extracted plane it points toward the camera (n . centroid < 0, d > 0).
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  /// Offset (m): the signed distance of the frame's origin to the plane along n.
  double d_m = 0.0;
  /// Mean of the inlier points (m).
  Eigen::Vector3d centroid_m = Eigen::Vector3d::Zero();
  /// Number of inlier points of the fit (points of the organized cloud at the extractor's
  /// processing resolution, i.e. full-resolution pixels / downsample^2).
  int inlier_count = 0;
  /// Mean squared point-to-plane distance of the inliers (m^2).
  double fit_mse_m2 = 0.0;
  /// Covariance of (n, d) (4 x 4, units 1 and m; rank 3 because |n| = 1): from the inliers'
  /// scatter and the per-point noise (max of the fit MSE and the depth noise model at the
  /// centroid's depth). See information_minimal() for the 3 x 3 form. It assumes independent
  /// per-pixel noise, so with tens of thousands of inliers it is optimistic for a real sensor
  /// (whose depth errors are correlated); a consumer may floor it (information_minimal's
  /// min_variance) or scale it.
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Zero();
  /// In-plane principal directions of the inliers (unit columns, orthogonal to n; the first is
  /// the direction of largest spread).
  Eigen::Matrix<double, 3, 2> axes = Eigen::Matrix<double, 3, 2>::Zero();
  /// Half-extents of the inliers along `axes` (m): sqrt(3) * standard deviation, i.e. the
  /// half-sides of a uniformly filled rectangle with the same second moments.
  Eigen::Vector2d half_extent_m = Eigen::Vector2d::Zero();
  /// Label of the plane in the extractor's label image (index + 1); 0 for planes made otherwise.
  int label = 0;

  /// Signed distance of a point to the plane (m), positive on the side n points to.
  double signed_distance(const Eigen::Vector3d& p) const { return normal.dot(p) + d_m; }
};

/// The plane observed in frame b expressed in frame a, given T_a_b (p_a = T_a_b * p_b):
/// n_a = R n_b, d_a = d_b - n_a . t. Centroid, axes and covariance are transformed along.
Plane transform_plane(const geometry::SE3& T_a_b, const Plane& plane_b);

/// Angle between the normals of two planes in the same frame (rad, in [0, pi]). Planes from an
/// extractor are oriented toward the camera, so a plane and its re-observation give ~0; pass
/// `ignore_sign = true` to compare unoriented planes (result in [0, pi/2]).
double normal_angle_rad(const Plane& a, const Plane& b, bool ignore_sign = false);

/// |d_a - d_b| (m) of two planes in the same frame; flips b's sign convention first when the
/// normals point in opposite directions, so it is the distance between two parallel planes.
double offset_distance_m(const Plane& a, const Plane& b);

/// Mean of the distances of each centroid to the other plane (m): a matching distance that,
/// unlike offset_distance_m(), does not grow with the planes' distance to the origin.
double centroid_distance_m(const Plane& a, const Plane& b);

/// Whether the inlier extents of two planes in the same frame overlap: b's extent rectangle
/// (centroid, axes, half_extent_m, grown by `margin_m`) is projected onto a's plane and tested
/// against a's rectangle (also grown) with the separating-axis test. Planes without an extent
/// (half_extent_m zero) overlap only within margin_m.
bool extents_overlap(const Plane& a, const Plane& b, double margin_m = 0.0);

/// An orthonormal basis (3 x 2) of the plane orthogonal to unit vector n (deterministic).
Eigen::Matrix<double, 3, 2> tangent_basis(const Eigen::Vector3d& n);

/// 3 x 3 covariance of the minimal parameters (theta_1, theta_2, d) of the plane, where the
/// normal is perturbed as n' = normalize(n + B theta), B = tangent_basis(n).
Eigen::Matrix3d covariance_minimal(const Plane& plane);

/// Inverse of covariance_minimal() (information matrix for a residual
/// r = [B^T (n_predicted - n_observed); d_predicted - d_observed]), regularized so that it is
/// finite: eigenvalues of the covariance are clamped below at `min_variance`.
Eigen::Matrix3d information_minimal(const Plane& plane, double min_variance = 1e-12);

/// Fits a plane to points by least squares (centroid + smallest eigenvector of the scatter),
/// with the normal oriented toward `viewpoint` (default: the origin), MSE, axes and extents
/// filled and the covariance computed with per-point noise `point_sigma_m` (m; <= 0: from the
/// fit MSE alone). Needs >= 3 non-collinear points; returns a Plane with inlier_count 0 otherwise.
Plane fit_plane(const Eigen::Ref<const Eigen::Matrix3Xd>& points, double point_sigma_m = 0.0,
                const Eigen::Vector3d& viewpoint = Eigen::Vector3d::Zero());

}  // namespace slam::planes
