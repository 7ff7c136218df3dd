#pragma once
/// @file
/// The floor's texture as a loop cue (docs/loop.md, "Floor-texture loops"): where a keyframe
/// sees nothing but floor, ORB finds a couple of points and the depth's shape fixes only height,
/// roll and pitch (one plane), but the floor's own faint texture (grain, speckle, stains) fixes
/// the rest: x, y and heading on the floor. A FloorPatch is the keyframe's view of the floor
/// resampled into a bird's-eye image on the body frame's ground plane (the body frame's
/// z = 0 plane is the floor the wheels stand on), band-pass filtered (the texture kept, the
/// lighting's gradients and the pixel noise out); two patches of the same floor differ by a
/// rotation and translation in the plane, which align_floor_patches() measures: phase
/// correlation over a fan of headings, the peak's sharpness and uniqueness checked (a tiled
/// floor repeats itself at every tile), then an intensity (ECC) refinement.
///
/// Threads: free functions on their own inputs.

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"

namespace slam::loop {

struct FloorPatchOptions {
  /// The patch's cells (m). (default: 5 mm)
  double resolution_m = 0.005;
  /// The floor area sampled: from near to far ahead of the camera's foot (the floor point below
  /// it) along the body's x axis, within +-half_width of the body's x axis (m). The simulator's
  /// camera (0.55 m up, 42 deg down) sees the floor from 0.28 to 1.46 m ahead of its foot; the
  /// patch keeps to the part seen at 5 mm or finer. (default: 0.42, 1.22, 0.36 m)
  double near_m = 0.42;
  double far_m = 1.22;
  double half_width_m = 0.36;
  /// The band kept: a difference of Gaussians of these sigmas (m). (default: 7.5 mm, 40 mm)
  double fine_sigma_m = 0.0075;
  double coarse_sigma_m = 0.04;
  /// With a depth image: a cell is floor only when the depth there is within this of the
  /// floor's expected depth (m), so that a wall, a box or a foot in the area is left out.
  /// (default: 0.03 m)
  double floor_tolerance_m = 0.03;
  /// A patch with fewer floor cells (a fraction of all) is no patch. (default: 0.6)
  double min_floor_fraction = 0.6;
  /// FloorPatch::self_similarity looks for the floor repeating itself at shifts of at least
  /// this (beyond the texture's own blur) that overlap at least this fraction of the cells.
  /// (default: 0.12 m, 0.25)
  double min_repeat_shift_m = 0.12;
  double min_repeat_overlap_fraction = 0.25;
};

/// A keyframe's bird's-eye view of the floor. Cell (row r, column c) is the body-frame floor
/// point x = far_m - r * resolution, y = half_width_m - c * resolution (rows run from far to
/// near, columns from left to right; far_m here is in the body frame: the option's plus the
/// camera's x). `values` are band-passed intensities, normalized to zero mean and unit
/// variance over the floor cells and faded to zero over twice the coarse sigma towards their
/// edge (the blurs' edge effects, the same in every patch, must not correlate); `valid` marks
/// those cells (1) and the ones outside the image, off the floor, at the patch's border or near
/// such a cell (0).
struct FloorPatch {
  int rows = 0, cols = 0;
  double resolution_m = 0.005;
  double far_m = 0.0, half_width_m = 0.0;
  /// The values, kept as value * kValueScale rounded to 8 bits (+-4 sigma: a keyframe's patch
  /// is 23 kB instead of 93 kB).
  static constexpr float kValueScale = 32.0f;
  std::vector<std::int8_t> values;
  std::vector<std::uint8_t> valid;
  float value(std::size_t i) const { return values[i] / kValueScale; }
  void set_value(std::size_t i, float v);
  /// The band-passed intensity's standard deviation over the floor cells before normalizing
  /// (grey levels): how much texture the floor shows.
  double contrast = 0.0;
  double floor_fraction = 0.0;
  /// How strongly the floor repeats itself within the patch (tiles, a grid of joints: the
  /// simulator's outdoor paving every 0.5 m): the normalized cross-correlation of the patch with
  /// itself shifted, at the shift (FloorPatchOptions::min_repeat_*) where it is highest; ~0 for
  /// a texture that does not repeat within the patch.
  double self_similarity = 0.0;

  bool empty() const { return values.empty(); }
  std::size_t bytes() const { return values.size() + valid.size(); }
};

/// Samples the floor seen in `color` (rgb8, bgr8 or mono8) into a FloorPatch. `depth` (may be
/// empty) leaves out what is not floor. An unusable image, a camera that does not see the
/// patch area, or too little of it on the floor give an empty patch (not an error: such a
/// keyframe has no floor cue).
FloorPatch make_floor_patch(const api::Image& color, const api::Image& depth, const api::CameraIntrinsics& camera,
                            const Eigen::Isometry3d& T_body_camera, const FloorPatchOptions& options = {});

struct FloorAlignOptions {
  /// Headings tried around the guess (rad), coarse then fine. (default: +-5 deg in 1 deg steps,
  /// then +-0.75 deg in 0.25 deg steps around the best)
  double yaw_range_rad = 0.0873;
  double yaw_step_rad = 0.01745;
  double fine_step_rad = 0.00436;
  /// Acceptance: the phase correlation's peak (the fraction of the spectrum's energy that agrees
  /// on one shift; on the simulator's sparse floor 0.24-0.39 for the same place 0-21 cm apart,
  /// 0.08-0.30 between different places), the normalized cross-correlation of the aligned
  /// patches over their overlap (0.66-0.80 against 0.18 at most), the overlap (a fraction of the
  /// match's floor cells), and the correlation at the second-best shift at most this fraction of
  /// the best one (a tiled floor fits itself a tile off). (default: 0.2, 0.5, 0.35, 0.6)
  double min_response = 0.2;
  double min_correlation = 0.5;
  double min_overlap_fraction = 0.35;
  double max_second_peak_ratio = 0.6;
  /// A floor that repeats itself within the patch (FloorPatch::self_similarity above this)
  /// aligns one period off as well as at the truth, and the second peak need not show it (a
  /// period's shift overlaps less): refused. The measure compares the near part of a patch
  /// with its far part, seen at a coarser resolution, and so stays well below the 0.9 that two
  /// patches one period apart reach: on the simulator's tiled and paved floors it is 0.40-0.94,
  /// on the sparse floor's speckle 0.15-0.31 (loop_bench floor). (default: 0.35)
  double max_self_similarity = 0.35;
};

/// What align_floor_patches() found.
struct FloorAlignment {
  bool accepted = false;
  /// The query's body in the match's body frame, on the floor: rotation about z and translation
  /// in x, y (z = 0).
  Eigen::Isometry3d T_match_query = Eigen::Isometry3d::Identity();
  double response = 0.0;           ///< phase correlation peak at the best heading
  double second_peak_ratio = 1.0;  ///< correlation at the second-best shift / correlation
  int overlap_cells = 0;           ///< floor cells valid in both, aligned
  double overlap_fraction = 0.0;   ///< overlap_cells / the match's floor cells
  double correlation = 0.0;        ///< refined normalized cross-correlation (ECC)
  double self_similarity = 0.0;    ///< the more self-similar patch's (FloorAlignOptions)
};

/// Aligns two patches of the same floor. `guess_yaw_rad`: the heading of the query in the
/// match's frame from tracking (the search is around it; the shift is found within half the
/// patch's size either way: the phase correlation is circular). Never throws; empty or
/// inconsistent patches, or patches of another geometry, are not accepted.
FloorAlignment align_floor_patches(const FloorPatch& query, const FloorPatch& match, double guess_yaw_rad,
                                   const FloorAlignOptions& options = {});

}  // namespace slam::loop
