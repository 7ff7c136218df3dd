#pragma once
/// @file
/// The 8-bit grayscale image every feature extractor of slam_features reads, so that a camera
/// frame is converted once and shared by the ORB and line extractors.

#include <cstdint>
#include <vector>

#include "api/samples.hpp"

namespace slam::features {

/// 8-bit grayscale image, row-major and contiguous (row stride == width).
struct GrayImage {
  int width = 0;                     ///< (px)
  int height = 0;                    ///< (px)
  std::vector<std::uint8_t> pixels;  ///< width * height intensities, row-major

  bool empty() const { return width <= 0 || height <= 0 || pixels.empty(); }
  std::uint8_t at(int x, int y) const {
    return pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                  static_cast<std::size_t>(x)];
  }
};

/// Converts an rgb8, bgr8 or mono8 api::Image to gray (ITU-R BT.601 weights, as OpenCV's
/// cvtColor), reusing `out`'s buffer. Throws std::invalid_argument for an empty image, a depth
/// format, or a buffer smaller than step * height.
void to_gray(const api::Image& image, GrayImage* out);
/// As above, returning a new image.
GrayImage to_gray(const api::Image& image);

}  // namespace slam::features
