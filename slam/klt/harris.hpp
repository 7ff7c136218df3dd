#pragma once
// Internal to slam_klt (not installed with the public headers): the Harris response of the
// corner detector, exactly as cv::cornerHarris(gray, R, block, 3, k) computes it (same scaling
// and borders) but into buffers the caller keeps between frames, since allocating the
// image-sized temporaries anew every frame cost ~20 ms of page faults on a virtual machine.

#include <opencv2/core.hpp>

namespace slam::klt::internal {

struct HarrisBuffers {
  cv::Mat dx, dy, xx, xy, yy, sxx, sxy, syy;
  cv::Mat response;  ///< CV_32F, the gray image's size
};

/// Harris response of an 8-bit gray image (block x block neighbourhood, Sobel 3, free
/// parameter k) into buffers.response.
void harris_response(const cv::Mat& gray, int block, double k, HarrisBuffers& buffers);

}  // namespace slam::klt::internal
