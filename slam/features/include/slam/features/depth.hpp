#pragma once
/// @file
/// Reading a depth image (kDepthU16 with its depth_scale, or kDepthF32 in metres) at a pixel.

#include "api/samples.hpp"

namespace slam::features {

/// Depth (m) at integer pixel (x, y) of a depth image, or 0 when outside the image, missing
/// (0, NaN) or outside [min_m, max_m]. Precondition: a kDepthU16 or kDepthF32 image whose
/// buffer holds step * height bytes.
double depth_at(const api::Image& depth, int x, int y, double min_m, double max_m);

}  // namespace slam::features
