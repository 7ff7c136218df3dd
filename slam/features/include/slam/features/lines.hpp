#pragma once
/// @file
/// Line features: segments by the Fast Line Detector (Lee et al. 2014, OpenCV contrib ximgproc)
/// with binary LBD descriptors (Zhang & Koch 2013, OpenCV contrib line_descriptor), their
/// matching, and back-projection of a segment into 3D with a depth image.

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "slam/features/gray_image.hpp"
#include "slam/features/matching.hpp"
#include "slam/features/orb.hpp"

namespace slam::features {

/// A 2D line segment in level-0 pixels. The direction start -> end is the one LBD uses (the
/// brighter side on a fixed hand), so it is stable between frames.
struct LineSegment {
  Eigen::Vector2f start = Eigen::Vector2f::Zero();  ///< (px)
  Eigen::Vector2f end = Eigen::Vector2f::Zero();    ///< (px)

  float length_px() const { return (end - start).norm(); }
  Eigen::Vector2f midpoint() const { return 0.5f * (start + end); }
  /// Direction angle atan2(dy, dx) in (-pi, pi] (rad).
  float angle_rad() const;
  /// The segment's line as (a, b, c) with a^2 + b^2 = 1: a x + b y + c = 0 (signed px distance).
  Eigen::Vector3f line_coefficients() const;
};

/// Segments and their LBD descriptors, index for index.
struct LineFeatures {
  std::vector<LineSegment> segments;
  std::vector<Descriptor> descriptors;

  std::size_t size() const { return segments.size(); }
  void clear() {
    segments.clear();
    descriptors.clear();
  }
};

struct LineOptions {
  float min_length_px = 30.0f;  ///< shorter segments are dropped (level-0 px) (default: 30)
  /// Detect on the image scaled by this factor (1: full resolution, 0.5: half, about 3x
  /// faster); endpoints are scaled back to level-0 pixels. At 0.5 endpoints are about 1 px
  /// less precise across the line and up to ~5 px short at corners. (default: 0.5)
  float detection_scale = 0.5f;
  /// Compute LBD on the image scaled by this factor (the band is then 7 scaled px wide per
  /// stripe). LBD costs ~0.1 ms per line at full resolution on this machine, ~0.04 at half.
  /// (default: 0.5)
  float descriptor_scale = 0.5f;
  /// Width of each of LBD's 9 stripes (px of the descriptor image). 7 is LBD's own; 5 saves
  /// ~30% of LBD's time for a slightly less distinctive descriptor. (default: 7)
  int lbd_band_width_px = 7;
  /// FLD: a point farther than this from the hypothesised line ends the segment (px).
  float fld_distance_threshold_px = 1.41421356f;
  double fld_canny_threshold_low = 50.0;  ///< FLD's Canny thresholds (default: 50, 50)
  double fld_canny_threshold_high = 50.0;
  int fld_canny_aperture = 3;  ///< (default: 3)
  bool fld_merge = false;      ///< FLD's merging of collinear segments
  /// Keep at most this many segments, the longest (0: all). (default: 0)
  int max_lines = 0;
  /// Segments are clipped to the image shrunk by this margin (px), e.g. so that LBD's band
  /// stays inside; what is left must still be min_length_px long. (default: 0: the image)
  float border_px = 0.0f;
};

/// FLD + LBD. Holds the OpenCV detector and descriptor between frames: one instance per thread.
class LineExtractor {
 public:
  /// Throws std::invalid_argument for invalid options.
  explicit LineExtractor(const LineOptions& options = {});
  ~LineExtractor();
  LineExtractor(const LineExtractor&) = delete;
  LineExtractor& operator=(const LineExtractor&) = delete;
  LineExtractor(LineExtractor&&) noexcept;
  LineExtractor& operator=(LineExtractor&&) noexcept;

  /// Detects segments and describes them, replacing `out`'s contents. A black image gives no
  /// segments. Throws std::invalid_argument for an empty image.
  void extract(const GrayImage& image, LineFeatures* out);
  LineFeatures extract(const GrayImage& image);
  /// Segments only (no descriptors).
  std::vector<LineSegment> detect(const GrayImage& image);

  const LineOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct LineMatchOptions {
  /// Hamming threshold on the 256-bit LBD descriptor (bits). (default: 80)
  int max_distance = 80;
  float ratio = 0.8f;  ///< best < ratio * second best, 1 disables (default: 0.8)
  /// Directions (start -> end) may differ by at most this (rad). (default: 0.35, 20 degrees)
  float max_angle_diff_rad = 0.35f;
  /// The shorter segment's projection onto the other's line must overlap it by at least this
  /// fraction of the shorter length. (default: 0.3)
  float min_overlap_ratio = 0.3f;
  /// Midpoints may be at most this far apart (px); 0 disables the check. (default: 0)
  float max_midpoint_distance_px = 0.0f;
};

/// Matches query to train segments: descriptor distance + ratio among the candidates that pass
/// the geometric checks (angle, overlap, midpoint distance); one match per train segment.
std::vector<Match> match_lines(const LineFeatures& query, const LineFeatures& train,
                               const LineMatchOptions& options = {});

/// A 3D segment in the camera frame (x right, y down, z forward; metres).
struct LineSegment3d {
  Eigen::Vector3d start_camera = Eigen::Vector3d::Zero();  ///< on the ray of the 2D start (m)
  Eigen::Vector3d end_camera = Eigen::Vector3d::Zero();    ///< on the ray of the 2D end (m)
  int num_inliers = 0;  ///< depth samples consistent with the fitted line
  int num_samples = 0;  ///< depth samples taken (with valid depth)
  double rms_m = 0.0;   ///< RMS distance of the inliers to the fitted line (m)

  Eigen::Vector3d direction() const { return (end_camera - start_camera).normalized(); }
  double length_m() const { return (end_camera - start_camera).norm(); }
};

struct BackprojectOptions {
  int max_samples = 40;      ///< depth samples along the segment, at most one per px (40)
  double min_depth_m = 0.1;  ///< depths outside [min, max] count as missing (default: 0.1)
  double max_depth_m = 8.0;  ///< (default: 8)
  /// A sample is an inlier within inlier_base_m + inlier_per_m2 * z^2 of the line (m), the
  /// shape of a structured-light depth error. (default: 0.01 + 0.005 z^2)
  double inlier_base_m = 0.01;
  double inlier_per_m2 = 0.005;
  double min_inlier_ratio = 0.6;  ///< of the samples with depth (default: 0.6)
  int min_inliers = 8;            ///< (default: 8)
  /// At each sample the nearest valid depth within this distance across the segment is taken
  /// (px), so that a line on an occluding edge takes the foreground depth. (default: 1)
  int across_px = 1;
  int ransac_iterations = 30;  ///< (default: 30, fixed seed)
};

/// Back-projects a 2D segment with a registered depth image (kDepthU16 with its depth_scale, or
/// kDepthF32 metres): samples depth along it, fits a 3D line robustly (RANSAC + least squares on
/// the inliers; depth outliers and the far side of depth edges are rejected), and returns the
/// points of that line on the rays of the segment's endpoints. nullopt when too few samples
/// agree or the line is nearly parallel to the endpoint rays. Throws std::invalid_argument when
/// the depth image is not a depth format or its size differs from the intrinsics'.
std::optional<LineSegment3d> backproject_line(const LineSegment& segment, const api::Image& depth,
                                              const api::CameraIntrinsics& intrinsics,
                                              const BackprojectOptions& options = {});

}  // namespace slam::features
