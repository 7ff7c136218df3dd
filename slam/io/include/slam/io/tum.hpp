#pragma once
/// @file
/// The TUM RGB-D benchmark's conventions: the published intrinsics of its Kinects and the
/// association of color and depth images by nearest timestamp, as its associate.py does it.

#include <cstddef>
#include <deque>
#include <filesystem>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

#include "api/calibration.hpp"
#include "slam/io/sensor_files.hpp"

namespace slam::io {

/// The published intrinsics (640 x 480; fx fy cx cy; k1 k2 p1 p2 k3) of the TUM RGB-D cameras, by
/// name: "freiburg1" / "fr1", "freiburg2" / "fr2", "freiburg3" / "fr3", "ros_default" (no
/// distortion). Throws DatasetError listing the known names for any other name.
api::CameraIntrinsics tum_intrinsics(std::string_view name);

/// The camera name ("freiburg1", "freiburg2", "freiburg3") a TUM folder name such as
/// "rgbd_dataset_freiburg2_xyz" contains, or nullopt.
std::optional<std::string_view> tum_camera_from_folder(const std::filesystem::path& folder);

/// The TUM tools' default association window (s).
inline constexpr double kTumMaxDifferenceS = 0.02;

/// Associates two lists of stamps exactly as the benchmark's associate.py (offset 0): every pair
/// with |a - b| < max_difference_s, sorted by (difference, a, b), taken greedily with each stamp
/// used once; the result (indices into first and second) sorted by first stamp. Stamps need not be
/// sorted; differences are exact integer nanoseconds where the Python script uses doubles.
std::vector<std::pair<std::size_t, std::size_t>> associate(
    const std::vector<api::Time>& first, const std::vector<api::Time>& second,
    double max_difference_s = kTumMaxDifferenceS);

/// A color image and the depth image associated with it.
struct AssociatedImages {
  ImageEntry color;
  ImageEntry depth;
};

/// Streams the association of a color and a depth index, with the result associate() gives on
/// the whole lists, without reading the lists up front: stamps are buffered only until no later
/// stamp can pair with them (a gap of max_difference_s in both streams), usually a frame or two.
class AssociatedImageReader {
 public:
  AssociatedImageReader(ImageListReader color, ImageListReader depth,
                        double max_difference_s = kTumMaxDifferenceS);
  /// The next pair in color-stamp order; nullopt when both indexes are exhausted.
  std::optional<AssociatedImages> next();

  std::size_t unmatched_color() const { return unmatched_color_; }  ///< so far
  std::size_t unmatched_depth() const { return unmatched_depth_; }  ///< so far
  StreamReport color_report() const { return color_.report(); }
  StreamReport depth_report() const { return depth_.report(); }

 private:
  void read_block();

  ImageListReader color_;
  ImageListReader depth_;
  std::int64_t max_difference_ns_;
  std::optional<ImageEntry> next_color_;
  std::optional<ImageEntry> next_depth_;
  std::deque<AssociatedImages> ready_;
  std::size_t unmatched_color_ = 0;
  std::size_t unmatched_depth_ = 0;
};

}  // namespace slam::io
