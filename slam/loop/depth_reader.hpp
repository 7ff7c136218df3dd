#pragma once
// Depth (m) at a pixel of a kDepthU16 or kDepthF32 image, for slam_loop's depth cloud and floor
// patch (private to slam/loop).

#include <cmath>
#include <cstdint>
#include <cstring>

#include "api/calibration.hpp"
#include "api/samples.hpp"

namespace slam::loop::internal {

// Depth (m) at a pixel, 0 when none or outside [min, max].
class DepthReader {
 public:
  DepthReader(const api::Image& image, double min_m, double max_m) : image_(image), min_m_(min_m), max_m_(max_m) {}
  double at(int u, int v) const {
    if (u < 0 || v < 0 || u >= image_.width || v >= image_.height) return 0.0;
    const std::uint8_t* row = image_.data->data() + static_cast<std::size_t>(v) * image_.step;
    double z = 0.0;
    if (image_.format == api::PixelFormat::kDepthU16) {
      std::uint16_t raw = 0;
      std::memcpy(&raw, row + 2 * static_cast<std::size_t>(u), 2);
      z = raw / image_.depth_scale;
    } else {
      float raw = 0.0f;
      std::memcpy(&raw, row + 4 * static_cast<std::size_t>(u), 4);
      z = raw;
    }
    return std::isfinite(z) && z >= min_m_ && z <= max_m_ ? z : 0.0;
  }

 private:
  const api::Image& image_;
  double min_m_, max_m_;
};

// A depth image of the camera's size in a depth format, its buffer as large as it says.
inline bool usable_depth(const api::Image& depth, const api::CameraIntrinsics& camera) {
  return !depth.empty() && depth.width == camera.width && depth.height == camera.height && camera.fx > 0 &&
         camera.fy > 0 &&
         (depth.format == api::PixelFormat::kDepthU16 || depth.format == api::PixelFormat::kDepthF32) &&
         (depth.format != api::PixelFormat::kDepthU16 || depth.depth_scale > 0) &&
         depth.step >= static_cast<std::size_t>(depth.width) * (depth.format == api::PixelFormat::kDepthU16 ? 2u : 4u) &&
         depth.data->size() >= depth.step * static_cast<std::size_t>(depth.height);
}

}  // namespace slam::loop::internal
