#pragma once
/// @file
/// Sensor samples as they flow from a source (dataset, simulator, live driver) into the engine.
/// Plain structs, no logic; JSON codecs live in api/json.hpp.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "api/time.hpp"

namespace api {

/// Pixel layout of an api::Image.
enum class PixelFormat : std::uint8_t {
  kRgb8,       ///< 3 x uint8, R G B
  kBgr8,       ///< 3 x uint8, B G R (OpenCV's order)
  kMono8,      ///< 1 x uint8
  kDepthU16,   ///< 1 x uint16, metres = value / depth_scale; 0 = no depth
  kDepthF32,   ///< 1 x float, metres; 0 or NaN = no depth
};

/// Bytes per pixel of a format.
constexpr int bytes_per_pixel(PixelFormat f) {
  switch (f) {
    case PixelFormat::kRgb8:
    case PixelFormat::kBgr8: return 3;
    case PixelFormat::kMono8: return 1;
    case PixelFormat::kDepthU16: return 2;
    case PixelFormat::kDepthF32: return 4;
  }
  return 0;
}

/// An image buffer shared between stages without copies (OpenCV stays out of api/).
struct Image {
  int width = 0;
  int height = 0;
  PixelFormat format = PixelFormat::kMono8;
  double depth_scale = 5000.0;  ///< units per metre, for kDepthU16 only (TUM: 5000)
  std::size_t step = 0;         ///< bytes per row
  std::shared_ptr<const std::vector<std::uint8_t>> data;

  bool empty() const { return !data || width == 0 || height == 0; }
};

/// One camera frame: color and, when the camera gives it, depth registered to color.
struct ImageFrame {
  Time t;
  Image color;
  Image depth;  ///< empty when the source has no depth
};

/// One IMU reading in the IMU frame.
struct ImuSample {
  Time t;
  Eigen::Vector3d gyro_radps = Eigen::Vector3d::Zero();   ///< angular rate (rad/s)
  Eigen::Vector3d accel_mps2 = Eigen::Vector3d::Zero();   ///< specific force (m/s^2)
};

/// Accumulated wheel rotation angles since the start of the run.
struct WheelSample {
  Time t;
  double left_rad = 0.0;   ///< left wheel angle (rad), positive drives forward
  double right_rad = 0.0;  ///< right wheel angle (rad), positive drives forward
};

/// A stamped 6-DoF pose: T_world_frame as translation + unit quaternion.
struct StampedPose {
  Time t;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();                           ///< position (m)
  Eigen::Vector4d q_xyzw = Eigen::Vector4d(0.0, 0.0, 0.0, 1.0);  ///< orientation, (x, y, z, w)
};

/// A ground-truth slip interval, as in slip.txt.
struct SlipInterval {
  enum class Wheel : std::uint8_t { kLeft, kRight, kBoth };
  Time t_start;
  Time t_end;
  Wheel wheel = Wheel::kBoth;
};

}  // namespace api
