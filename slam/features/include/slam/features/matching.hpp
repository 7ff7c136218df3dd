#pragma once
/// @file
/// Matching of binary descriptors: Hamming distance, brute force with a distance threshold and a
/// ratio test (and the optional rotation-consistency check of ORB-SLAM2), a grid over keypoints
/// for radius searches, and matching by projection for a tracker.

#include <Eigen/Core>
#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "slam/features/orb.hpp"

namespace slam::features {

/// Number of differing bits of two 256-bit descriptors (0..256). Inline for single pairs; its
/// popcount is whatever the caller's compile flags give (a library call without -mpopcnt), so
/// loops over many descriptors should use hamming_distances().
inline int hamming_distance(const Descriptor& a, const Descriptor& b) {
  int d = 0;
  for (std::size_t i = 0; i < 32; i += 8) {
    std::uint64_t x;
    std::uint64_t y;
    std::memcpy(&x, a.data() + i, 8);
    std::memcpy(&y, b.data() + i, 8);
    d += std::popcount(x ^ y);
  }
  return d;
}

/// Distances of `query` to every descriptor of `train` (out[i] for train[i]; `out` holds
/// train.size() ints). Uses the CPU's POPCNT instruction when it has one (checked once at run
/// time), about 5x faster than the portable popcount.
void hamming_distances(const Descriptor& query, std::span<const Descriptor> train, int* out);
/// As above for train[indices[i]] -> out[i].
void hamming_distances(const Descriptor& query, std::span<const Descriptor> train,
                       std::span<const int> indices, int* out);

/// One correspondence: query[query_index] <-> train[train_index].
struct Match {
  int query_index = -1;
  int train_index = -1;
  int distance = 0;  ///< Hamming distance (bits)
};

struct MatchOptions {
  /// Accept a match only at this Hamming distance or below (bits). The paper takes [50, 100];
  /// ORB-SLAM2 uses 50 (TH_LOW) where a pose already constrains the search and 100 (TH_HIGH)
  /// where it does not. 64 (a quarter of the bits) keeps most true matches of steered BRIEF
  /// under viewpoint change while random pairs (mean ~128, sd ~8 bits) are > 7 sd away.
  /// (default: 64)
  int max_distance = 64;
  /// Lowe's ratio test: keep the best match only if best < ratio * second best. 1 disables it.
  /// (default: 0.8)
  float ratio = 0.8f;
  /// Keep only matches whose rotation (train angle - query angle) falls in the `rotation_bins`
  /// largest of 30 histogram bins, as ORB-SLAM2's CheckOrientation. Needs keypoints.
  /// (default: false)
  bool check_orientation = false;
  int rotation_bins = 3;  ///< bins kept by the orientation check (default: 3)
};

/// Brute-force matching of every query descriptor against every train descriptor. Each train
/// descriptor ends in at most one match (the query with the smaller distance keeps it). Matches
/// are sorted by query index.
std::vector<Match> match_descriptors(std::span<const Descriptor> query,
                                     std::span<const Descriptor> train,
                                     const MatchOptions& options = {});

/// As match_descriptors() on the features' descriptors, then the orientation check when
/// options.check_orientation.
std::vector<Match> match_features(const OrbFeatures& query, const OrbFeatures& train,
                                  const MatchOptions& options = {});

/// ORB-SLAM2's rotation-consistency check: keeps the matches whose angle difference
/// (train - query) is in the `bins_kept` most populated of 30 bins of 12 degrees.
std::vector<Match> filter_by_orientation(const std::vector<Match>& matches,
                                         std::span<const Keypoint> query,
                                         std::span<const Keypoint> train, int bins_kept = 3);

/// A uniform grid over keypoint positions for radius searches (search by projection).
class KeypointGrid {
 public:
  KeypointGrid() = default;
  /// Indexes `keypoints` (positions in pixels of an image of width x height) in cells of
  /// `cell_size_px`. Keypoints outside the image go to the nearest border cell. Throws
  /// std::invalid_argument for a non-positive size or cell size.
  void build(std::span<const Keypoint> keypoints, int width, int height,
             float cell_size_px = 16.0f);

  /// Indices (ascending) of the keypoints with |uv - center| <= radius_px and octave in
  /// [min_octave, max_octave] (max_octave < 0: no upper bound), written to `out` (cleared first).
  void query(const Eigen::Vector2f& center, float radius_px, int min_octave, int max_octave,
             std::vector<int>* out) const;
  std::vector<int> query(const Eigen::Vector2f& center, float radius_px, int min_octave = 0,
                         int max_octave = -1) const;

  std::size_t size() const { return uv_.size(); }

 private:
  int cols_ = 0;
  int rows_ = 0;
  float inv_cell_ = 1.0f;
  std::vector<int> cell_start_;  // CSR layout: keypoints of cell c are
  std::vector<int> cell_items_;  // cell_items_[cell_start_[c] .. cell_start_[c + 1])
  std::vector<Eigen::Vector2f> uv_;
  std::vector<int> octave_;
};

/// A landmark to look for in a frame: where it should appear, what it looks like, at what scale.
struct ProjectionQuery {
  Eigen::Vector2f uv = Eigen::Vector2f::Zero();  ///< predicted position (level-0 px)
  Descriptor descriptor{};                       ///< the landmark's representative descriptor
  int predicted_octave = 0;                      ///< e.g. ScalePyramid::predict_octave
  float radius_factor = 1.0f;  ///< widens the window (ORB-SLAM2: 1, or 1.5 for oblique views)
};

struct ProjectionMatchOptions {
  /// Search radius on level 0 (px); on the predicted octave l it is
  /// radius_px * scale_factors[l] * radius_factor. (default: 15, ORB-SLAM2's window when
  /// tracking an RGB-D frame with the motion model; its local-map search uses 4..12)
  float radius_px = 15.0f;
  /// Candidates may be on predicted_octave - octave_window .. predicted_octave + octave_window.
  /// (default: 1, as ORB-SLAM2)
  int octave_window = 1;
  int max_distance = 64;  ///< Hamming threshold (bits), see MatchOptions::max_distance
  /// Reject when the best is not below ratio * second best on the same octave (ORB-SLAM2's
  /// test: the same corner is often detected on two neighbouring levels with nearly the same
  /// descriptor, which must not count as ambiguity). 1 disables it. (default: 0.8)
  float ratio = 0.8f;
};

/// Matches each query to the best keypoint in its window. Returns one entry per query, in
/// order: the keypoint index, or -1 when none passes. A keypoint is given to at most one query
/// (the one with the smaller distance). `frame` and `grid` must describe the same keypoints.
std::vector<int> match_by_projection(std::span<const ProjectionQuery> queries,
                                     const OrbFeatures& frame, const KeypointGrid& grid,
                                     const ScalePyramid& pyramid,
                                     const ProjectionMatchOptions& options = {},
                                     std::vector<int>* distances = nullptr);

}  // namespace slam::features
