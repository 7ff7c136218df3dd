#pragma once
// New map points by triangulation between keyframes (internal to slam_rgbd), for the keypoints
// that got none from depth: no depth, or beyond the close range (the paper's Fig. 2, ORB-SLAM2's
// CreateNewMapPoints). Candidates of two keyframes are matched by descriptor along the epipolar
// line, triangulated (linear, two views), and kept when both rays agree: positive depth,
// enough parallax, reprojection within chi-square, distances consistent with the octaves.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "residuals.hpp"
#include "slam/map/map.hpp"

namespace slam::rgbd::internal {

struct TriangulationOptions {
  int max_hamming = 50;            ///< descriptor distance of a match (ORB-SLAM2's TH_LOW)
  float ratio = 0.8f;              ///< best / second best among the epipolar candidates
  double min_baseline_m = 0.05;    ///< keyframe pairs closer than this are skipped
  double max_parallax_cos = 0.9998;  ///< rays closer than ~1.1 deg do not fix a depth
  double chi2 = 5.991;             ///< reprojection test, 2 dof, 95%
  double point_sigma_px = 1.0;     ///< at octave 0; times the octave's scale
  double scale_factor = 1.2;       ///< between octaves (the distance/octave consistency test)
  double max_distance_m = 30.0;    ///< farther triangulated points are dropped
};

/// The part of one keyframe the triangulation needs, copied out of the map.
struct TriangulationView {
  map::Id keyframe = map::kNoId;
  Eigen::Isometry3d T_camera_world = Eigen::Isometry3d::Identity();
  std::vector<int> index;  ///< keypoint index in the keyframe of each candidate
  std::vector<map::KeyPointObs> keypoints;
  std::vector<map::Descriptor> descriptors;
};

struct TriangulatedPoint {
  int index_a = -1, index_b = -1;  ///< keypoint indices in the two keyframes
  Eigen::Vector3d p_world_m = Eigen::Vector3d::Zero();
};

/// The candidates of a keyframe: its keypoints without a map point.
TriangulationView triangulation_view(const map::KeyFrame& keyframe);

/// Matches and triangulates the candidates of `a` against those of `b`; each candidate is used
/// at most once.
std::vector<TriangulatedPoint> triangulate(const TriangulationView& a, const TriangulationView& b, const Pinhole& K,
                                           const TriangulationOptions& options);

}  // namespace slam::rgbd::internal
