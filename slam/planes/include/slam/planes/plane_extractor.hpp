#pragma once
/// @file
/// Plane extraction from a depth image by agglomerative hierarchical clustering (AHC) on the
/// organized point cloud, after Feng, Taguchi & Kamat, "Fast plane extraction in organized point
/// clouds using agglomerative hierarchical clustering" (ICRA 2014):
///   1. back-project the depth image into an organized cloud (optionally every 2nd pixel);
///   2. cut it into square blocks; reject blocks with missing depth, a depth discontinuity or a
///      plane-fit RMS above the depth-dependent threshold;
///   3. build the 4-connected graph of the remaining blocks; repeatedly take the node with the
///      lowest plane-fit MSE (min-heap) and merge it with the neighbour giving the lowest merged
///      MSE (fits from incremental sums: count, sum, 3 x 3 sum of outer products); a node whose
///      best merge exceeds the threshold leaves the graph, as a plane when it is large enough;
///   4. refine at pixel level: drop block pixels far from their plane, grow each plane into the
///      pixels of the adjacent unassigned blocks that fit it, refit with all inliers;
///   5. merge planes that are the same plane but were cut apart in the image (optional).
/// The depth noise model (sigma growing with z^2, as a RealSense D435) sets every threshold.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "slam/planes/plane.hpp"

namespace slam::planes {

/// Axial depth noise sigma(z) = base_m + quadratic_per_m * (z - z_offset_m)^2 (m). Defaults: the
/// simulator's D435i model (1.2 mm + 1.9 mm/m^2 (z - 0.4 m)^2: 2 mm at 1 m, 26 mm at 4 m).
struct DepthNoiseModel {
  double base_m = 0.0012;            ///< sigma at z_offset_m (m) (default 1.2 mm)
  double quadratic_per_m = 0.0019;   ///< growth (1/m, i.e. m per m^2) (default 1.9e-3)
  double z_offset_m = 0.4;           ///< depth of the minimum (m) (default 0.4 m)
  double sigma_m(double z_m) const {
    const double dz = z_m - z_offset_m;
    return base_m + quadratic_per_m * dz * dz;
  }
};

/// Options of a PlaneExtractor. Pixel counts are in full-resolution pixels unless said otherwise.
struct PlaneExtractionOptions {
  /// Processing resolution: 1 = every pixel, 2 = every 2nd pixel in both directions (default 2).
  int downsample = 2;
  /// Block side in processing pixels (default 8, i.e. 16 x 16 full-resolution pixels at
  /// downsample 2).
  int block_size_px = 8;
  double min_depth_m = 0.2;  ///< depth below this is missing (m) (default 0.2)
  double max_depth_m = 6.0;  ///< depth beyond this is missing (m) (default 6; noise 61 mm there)
  /// A block is rejected when more than this fraction of its pixels has no depth (default 0.2;
  /// Feng et al. reject any missing pixel, which fragments planes when a sensor drops scattered
  /// pixels: 1% missing pixels already reject half of the 8 x 8 blocks).
  double max_missing_fraction = 0.2;
  /// Depth discontinuity: neighbouring processing pixels with |z1 - z2| above
  /// discontinuity_factor * z * (pixel angle, rad) + 3 sqrt(2) sigma(z) + discontinuity_min_m
  /// reject the block (the depth step between neighbouring pixels on a plane seen at incidence
  /// theta is about z * angle * tan(theta); default factor 5: planes up to ~79 deg incidence
  /// pass). The same test stops the pixel refinement from growing across a step.
  double discontinuity_factor = 5.0;
  double discontinuity_min_m = 0.005;  ///< (m) (default 0.005)
  /// Merge threshold on the plane-fit RMS: merge_sigma_factor * sigma + merge_margin_m, where
  /// sigma^2 is the mean of sigma(z)^2 over the merged node's points (so the threshold follows
  /// the depths of the points, growing with z^2) (default 1.5 sigma + 2 mm). The same test
  /// rejects initial blocks.
  double merge_sigma_factor = 1.5;
  double merge_margin_m = 0.002;  ///< (m) (default 0.002)
  /// A block is also rejected when one of its pixels lies farther from the block's plane than
  /// max_block_residual_sigma * sigma(z) + merge_margin_m: this catches blocks straddling a depth
  /// step too small for the discontinuity test (default 4).
  double max_block_residual_sigma = 4.0;
  /// Largest angle between the normals of two nodes that may merge (rad) (default 20 deg).
  double max_merge_angle_rad = 0.3490658503988659;
  /// Smallest plane kept, in full-resolution pixels of inliers (default 3000, Feng's minimum
  /// support at 640 x 480).
  int min_plane_pixels = 3000;
  /// Pixel refinement: a pixel is an inlier when its distance to the plane is below
  /// refine_sigma_factor * sigma(z) + merge_margin_m (default 3).
  double refine_sigma_factor = 3.0;
  bool refine = true;        ///< run the pixel-level refinement (default true)
  /// Merge extracted planes that are the same infinite plane though not connected in the image
  /// (a floor cut in two by an obstacle or a hole): normals within coplanar_max_angle_rad, each
  /// centroid within coplanar_sigma_factor * sigma + merge_margin_m of the other plane (sigma as
  /// for the merge threshold), and the merged fit passing the merge threshold (default true).
  bool merge_coplanar = true;
  double coplanar_max_angle_rad = 0.05235987755982988;  ///< (rad) (default 3 deg)
  double coplanar_sigma_factor = 2.0;                     ///< (default 2)
  bool output_labels = true;  ///< fill PlaneExtractionResult::labels (default true)
  DepthNoiseModel noise;
};

/// Why a frame gave no planes, when it is the input's fault.
enum class PlaneExtractionStatus : std::uint8_t {
  kOk,             ///< the frame was processed (it may still hold no plane)
  kEmptyDepth,     ///< the depth image is empty
  kBadFormat,      ///< not kDepthU16 / kDepthF32, bad step, buffer too small, depth_scale <= 0
  kSizeMismatch,   ///< the depth image's size differs from the intrinsics'
  kNoValidDepth,   ///< no pixel with depth in [min_depth_m, max_depth_m]
};

/// Human-readable name of a status ("ok", "empty depth", ...).
const char* to_string(PlaneExtractionStatus status);

/// Result of one frame.
struct PlaneExtractionResult {
  PlaneExtractionStatus status = PlaneExtractionStatus::kOk;
  std::string message;        ///< details when status != kOk
  std::vector<Plane> planes;  ///< largest first; planes[i].label == i + 1
  /// Per-pixel plane labels at the processing resolution (width / downsample x height /
  /// downsample, kMono8): 0 = no plane, k = planes[k - 1]. At most 254 planes are labelled:
  /// planes beyond the 254th stay in `planes` but have label 0 in the image. Empty when
  /// output_labels is false or status != kOk.
  api::Image labels;
  int label_downsample = 1;   ///< full-resolution pixels per label pixel
  int valid_blocks = 0;       ///< blocks that passed the block tests (diagnostics)
  int total_blocks = 0;       ///< blocks in the grid
};

/// Extracts planes from depth images of one camera. Holds scratch buffers: not thread-safe; use
/// one extractor per thread. Copy is deleted (the buffers are large).
class PlaneExtractor {
 public:
  /// Throws std::invalid_argument for inconsistent options (downsample not 1 or 2, block size
  /// < 2, min_depth >= max_depth, negative factors) or bad intrinsics (size or focal <= 0).
  /// Lens distortion is honoured (the pixel rays are undistorted once, here).
  PlaneExtractor(const PlaneExtractionOptions& options, const api::CameraIntrinsics& intrinsics);
  ~PlaneExtractor();
  PlaneExtractor(const PlaneExtractor&) = delete;
  PlaneExtractor& operator=(const PlaneExtractor&) = delete;
  PlaneExtractor(PlaneExtractor&&) noexcept;
  PlaneExtractor& operator=(PlaneExtractor&&) noexcept;

  /// Planes of one depth image (kDepthU16 with its depth_scale, or kDepthF32 in metres, 0 / NaN
  /// = missing), registered to the camera of the intrinsics. Bad input gives a status, never
  /// an exception.
  PlaneExtractionResult extract(const api::Image& depth);

  const PlaneExtractionOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace slam::planes
