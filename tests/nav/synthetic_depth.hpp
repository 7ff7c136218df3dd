#pragma once
// Synthetic depth images for the nav tests: a pinhole camera looking at the floor (z = 0) and
// axis-aligned boxes, ray-cast exactly (no noise), as kDepthF32.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"

namespace nav::testing {

struct Box {
  Eigen::Vector3d min, max;
};

inline api::CameraIntrinsics small_camera() { return api::CameraIntrinsics{160, 120, 153.75, 153.75, 79.5, 59.5, {}}; }

/// Camera at (x, y, height) heading yaw, optical axis tilted down by tilt_deg (x right, y down,
/// z forward).
inline Eigen::Isometry3d camera_pose(double x, double y, double yaw, double height = 0.55, double tilt_deg = 15.0) {
  const double t = tilt_deg * M_PI / 180.0;
  const Eigen::Vector3d fwd(std::cos(yaw), std::sin(yaw), 0.0);
  const Eigen::Vector3d z = std::cos(t) * fwd - std::sin(t) * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d xr(std::sin(yaw), -std::cos(yaw), 0.0);
  const Eigen::Vector3d yd = z.cross(xr);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = xr;
  T.linear().col(1) = yd;
  T.linear().col(2) = z;
  T.translation() = Eigen::Vector3d(x, y, height);
  return T;
}

inline double ray_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Box& b) {
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) {
      if (o[i] < b.min[i] || o[i] > b.max[i]) return std::numeric_limits<double>::infinity();
      continue;
    }
    double a = (b.min[i] - o[i]) / d[i], c = (b.max[i] - o[i]) / d[i];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
    if (t0 > t1) return std::numeric_limits<double>::infinity();
  }
  return t0 > 1e-9 ? t0 : std::numeric_limits<double>::infinity();
}

/// Depth (camera z, m; 0 = no return beyond max_depth_m) of the floor and boxes.
inline api::Image render_depth(const api::CameraIntrinsics& K, const Eigen::Isometry3d& T_world_camera,
                               const std::vector<Box>& boxes, double max_depth_m = 8.0) {
  auto buf = std::make_shared<std::vector<std::uint8_t>>(static_cast<std::size_t>(K.width * K.height) * 4);
  const Eigen::Vector3d o = T_world_camera.translation();
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3d d = T_world_camera.linear() * Eigen::Vector3d((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
      double t = std::numeric_limits<double>::infinity();
      if (d.z() < 0.0) t = -o.z() / d.z();  // floor
      for (const Box& b : boxes) t = std::min(t, ray_box(o, d, b));
      // With the camera-frame direction's z = 1, t is the depth.
      const float z = (std::isfinite(t) && t <= max_depth_m) ? static_cast<float>(t) : 0.0f;
      std::memcpy(buf->data() + (static_cast<std::size_t>(v) * K.width + u) * 4, &z, 4);
    }
  }
  api::Image img;
  img.width = K.width;
  img.height = K.height;
  img.format = api::PixelFormat::kDepthF32;
  img.step = static_cast<std::size_t>(K.width) * 4;
  img.data = buf;
  return img;
}

}  // namespace nav::testing
