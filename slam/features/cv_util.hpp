#pragma once
// Internal: OpenCV views of slam_features' own image types.

#include <opencv2/core.hpp>

#include "slam/features/gray_image.hpp"

namespace slam::features::internal {

/// A cv::Mat header over the image's pixels (no copy; OpenCV only reads it).
inline cv::Mat as_mat(const GrayImage& image) {
  return cv::Mat(image.height, image.width, CV_8UC1,
                 const_cast<std::uint8_t*>(image.pixels.data()));
}

}  // namespace slam::features::internal
