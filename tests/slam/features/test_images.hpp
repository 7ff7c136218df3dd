#pragma once
// Synthetic images for the feature tests (OpenCV draws them; the library sees GrayImage).

#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "slam/features/gray_image.hpp"

namespace slam::features::testing {

inline GrayImage to_gray_image(const cv::Mat& m) {
  CV_Assert(m.type() == CV_8UC1);
  GrayImage g;
  g.width = m.cols;
  g.height = m.rows;
  g.pixels.resize(static_cast<std::size_t>(m.cols) * m.rows);
  for (int y = 0; y < m.rows; ++y) {
    std::memcpy(g.pixels.data() + static_cast<std::size_t>(y) * m.cols, m.ptr(y), m.cols);
  }
  return g;
}

/// A textured scene: random filled rectangles and circles of random gray levels, then a light
/// blur. Deterministic for a seed.
inline cv::Mat textured_image(int width, int height, unsigned seed, int shapes = 900) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> gray(0, 255);
  std::uniform_int_distribution<int> ux(0, width - 1);
  std::uniform_int_distribution<int> uy(0, height - 1);
  std::uniform_int_distribution<int> size(3, 18);
  cv::Mat img(height, width, CV_8UC1, cv::Scalar(128));
  for (int i = 0; i < shapes; ++i) {
    const cv::Point p(ux(rng), uy(rng));
    if (i % 2 == 0) {
      cv::rectangle(img, p, p + cv::Point(size(rng), size(rng)), cv::Scalar(gray(rng)), cv::FILLED);
    } else {
      cv::circle(img, p, size(rng) / 2 + 1, cv::Scalar(gray(rng)), cv::FILLED, cv::LINE_AA);
    }
  }
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.8);
  return img;
}

}  // namespace slam::features::testing
