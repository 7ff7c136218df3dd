#pragma once
/// @file
/// ORB point features, ORB-SLAM2 style: an image pyramid, FAST corners spread over a grid of
/// cells on every level (a lower fallback threshold in cells where the first finds nothing) and
/// thinned by a quadtree to the level's share of the requested number, orientation by intensity
/// centroid, and a 256-bit steered BRIEF descriptor on the Gaussian-blurred level.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "slam/features/gray_image.hpp"

namespace slam::features {

/// 256-bit binary descriptor (ORB points and LBD lines alike).
using Descriptor = std::array<std::uint8_t, 32>;

/// One ORB keypoint.
struct Keypoint {
  Eigen::Vector2f uv = Eigen::Vector2f::Zero();  ///< position in level-0 pixels (x right, y down)
  int octave = 0;          ///< pyramid level it was detected on (0 = full resolution)
  float angle_deg = 0.0f;  ///< orientation in [0, 360) degrees, image axes (x right, y down)
  float response = 0.0f;   ///< FAST corner score (intensity units)
  float size_px = 31.0f;   ///< patch diameter in level-0 pixels (patch size * level scale)
};

/// Keypoints and their descriptors, index for index.
struct OrbFeatures {
  std::vector<Keypoint> keypoints;
  std::vector<Descriptor> descriptors;

  std::size_t size() const { return keypoints.size(); }
  void clear() {
    keypoints.clear();
    descriptors.clear();
  }
};

/// The scale of each pyramid level and the measurement variance it implies, as ORB-SLAM2's
/// mvScaleFactor / mvLevelSigma2: a keypoint on level l has a pixel standard deviation of
/// scale_factors[l] (level-0 pixels), so its information matrix is inv_level_sigma2[l] * I.
struct ScalePyramid {
  int num_levels = 8;
  float scale_factor = 1.2f;             ///< scale between consecutive levels
  std::vector<float> scale_factors;      ///< scale_factor^l (level-0 px per level-l px)
  std::vector<float> inv_scale_factors;  ///< 1 / scale_factors[l]
  std::vector<float> level_sigma2;       ///< scale_factors[l]^2 (px^2)
  std::vector<float> inv_level_sigma2;   ///< 1 / level_sigma2[l] (1/px^2)

  /// Levels and factors for `num_levels` levels (>= 1) spaced by `scale_factor` (> 1).
  /// Throws std::invalid_argument otherwise.
  static ScalePyramid make(int num_levels, float scale_factor);

  /// ORB-SLAM2's PredictScale: the level on which a point last seen at `distance_m` on level
  /// `reference_octave` is expected when it is at `current_distance_m`, clamped to the levels.
  int predict_octave(float reference_distance_m, int reference_octave,
                     float current_distance_m) const;
};

struct OrbOptions {
  int num_features = 1000;     ///< keypoints wanted over all levels (default: 1000)
  int num_levels = 8;          ///< pyramid levels (default: 8)
  float scale_factor = 1.2f;   ///< scale between levels (default: 1.2)
  int fast_threshold = 20;     ///< FAST threshold tried first in each cell (default: 20)
  int fast_threshold_min = 7;  ///< fallback threshold in cells where the first finds none (7)
  int cell_size_px = 30;       ///< FAST detection cell size on every level (px) (default: 30)
  /// Keypoints keep this distance from the image border (px, on their level) so the rotated
  /// 31x31 patch and the 7x7 blur stay inside the image. (default: 19, as ORB-SLAM2)
  int edge_threshold_px = 19;
};

/// The ORB extractor. Holds its pyramid buffers between frames, so one instance serves one
/// thread; make one per thread.
class OrbExtractor {
 public:
  /// Throws std::invalid_argument for invalid options (no features, levels < 1, scale <= 1, ...).
  explicit OrbExtractor(const OrbOptions& options = {});
  ~OrbExtractor();
  OrbExtractor(const OrbExtractor&) = delete;
  OrbExtractor& operator=(const OrbExtractor&) = delete;
  OrbExtractor(OrbExtractor&&) noexcept;
  OrbExtractor& operator=(OrbExtractor&&) noexcept;

  /// Detects and describes keypoints of `image`, replacing `out`'s contents (its buffers are
  /// reused). An image with no corners (e.g. all black) gives zero keypoints. Throws
  /// std::invalid_argument for an empty image.
  void extract(const GrayImage& image, OrbFeatures* out);
  OrbFeatures extract(const GrayImage& image);

  const ScalePyramid& pyramid() const;
  const OrbOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace slam::features
