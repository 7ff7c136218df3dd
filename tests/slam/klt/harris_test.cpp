// The tracker's Harris response must be cv::cornerHarris's: the absolute floor
// (TrackerOptions::min_harris_response) was calibrated on cv::cornerHarris values.
#include "harris.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace slam::klt {
namespace {

cv::Mat textured(int w, int h, unsigned seed) {
  cv::Mat noise(h / 8, w / 8, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat img;
  cv::resize(noise, img, cv::Size(w, h), 0, 0, cv::INTER_CUBIC);  // blobs and corners
  cv::Mat fine(h, w, CV_8UC1);
  rng.fill(fine, cv::RNG::NORMAL, 0, 3);
  return img + fine;
}

TEST(HarrisResponse, EqualsCvCornerHarris) {
  internal::HarrisBuffers buffers;
  for (int block : {3, 5}) {
    for (unsigned seed : {1u, 2u}) {
      const cv::Mat gray = textured(160, 120, seed);
      cv::Mat expected;
      cv::cornerHarris(gray, expected, block, 3, 0.04);
      internal::harris_response(gray, block, 0.04, buffers);  // buffers reused across sizes
      ASSERT_EQ(buffers.response.size(), expected.size());
      double max_value = 0.0;
      cv::minMaxLoc(cv::abs(expected), nullptr, &max_value);
      ASSERT_GT(max_value, 0.0);
      const double diff = cv::norm(buffers.response, expected, cv::NORM_INF);
      EXPECT_LT(diff, 1e-5 * max_value) << "block " << block << " seed " << seed;
    }
  }
}

TEST(HarrisResponse, ReusesItsBuffers) {
  internal::HarrisBuffers buffers;
  const cv::Mat gray = textured(160, 120, 3);
  internal::harris_response(gray, 3, 0.04, buffers);
  const uchar* data = buffers.response.data;
  const uchar* dx = buffers.dx.data;
  internal::harris_response(textured(160, 120, 4), 3, 0.04, buffers);
  EXPECT_EQ(buffers.response.data, data);
  EXPECT_EQ(buffers.dx.data, dx);
}

}  // namespace
}  // namespace slam::klt
