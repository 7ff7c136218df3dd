#pragma once
// Analytic depth images of planar scenes for the plane tests.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "slam/geometry/se3.hpp"
#include "slam/planes/plane_extractor.hpp"

namespace slam::planes::testing {

/// A world plane n . p + d = 0, optionally limited to a region (a predicate on the world point).
struct WorldPlane {
  Eigen::Vector3d n;
  double d;
  std::function<bool(const Eigen::Vector3d&)> region;  // empty: infinite
};

/// Camera at `position` with the given yaw (about world z, rad) and pitch (down, rad); camera
/// frame x right, y down, z forward; world z up.
inline geometry::SE3 camera_pose(const Eigen::Vector3d& position, double yaw, double pitch_down) {
  const Eigen::Vector3d f(std::cos(yaw) * std::cos(pitch_down), std::sin(yaw) * std::cos(pitch_down),
                          -std::sin(pitch_down));
  const Eigen::Vector3d r(std::sin(yaw), -std::cos(yaw), 0.0);
  const Eigen::Vector3d dn = f.cross(r);
  Eigen::Matrix3d R;
  R.col(0) = r;
  R.col(1) = dn;
  R.col(2) = f;
  return geometry::SE3(geometry::SO3::from_matrix(R), position);
}

/// The plane in the camera frame, oriented toward the camera (d > 0).
inline Eigen::Vector4d plane_in_camera(const WorldPlane& p, const geometry::SE3& T_world_camera) {
  const Eigen::Matrix3d R = T_world_camera.rotation();
  Eigen::Vector3d n = R.transpose() * p.n;
  double d = p.d + p.n.dot(T_world_camera.translation());
  if (d < 0.0) {
    n = -n;
    d = -d;
  }
  return Eigen::Vector4d(n.x(), n.y(), n.z(), d);
}

struct Rendered {
  api::Image depth;
  std::vector<int> owner;  // per pixel: index of the visible plane, -1 none
};

/// Renders depth (kDepthU16, 5000 units/m) by ray casting; noise sigma(z) from `noise` when
/// `noisy`, seeded.
inline Rendered render_depth(const api::CameraIntrinsics& K, const geometry::SE3& T_world_camera,
                             const std::vector<WorldPlane>& planes, bool noisy,
                             std::uint32_t seed = 1, const DepthNoiseModel& noise = {},
                             double max_depth_m = 8.0) {
  Rendered out;
  const double scale = 5000.0;
  auto buf = std::make_shared<std::vector<std::uint8_t>>(static_cast<std::size_t>(K.width) *
                                                         K.height * 2);
  out.owner.assign(static_cast<std::size_t>(K.width) * K.height, -1);
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Eigen::Matrix3d R = T_world_camera.rotation();
  const Eigen::Vector3d o = T_world_camera.translation();
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      const Eigen::Vector3d ray_c((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
      const Eigen::Vector3d ray_w = R * ray_c;
      double best = std::numeric_limits<double>::infinity();
      int who = -1;
      for (int k = 0; k < static_cast<int>(planes.size()); ++k) {
        const double den = planes[k].n.dot(ray_w);
        if (std::abs(den) < 1e-12) continue;
        const double t = -(planes[k].n.dot(o) + planes[k].d) / den;
        if (t <= 0.0 || t >= best) continue;
        if (planes[k].region && !planes[k].region(o + t * ray_w)) continue;
        best = t;
        who = k;
      }
      std::uint16_t raw = 0;
      if (who >= 0 && best < max_depth_m) {
        double z = best;  // ray_c has z = 1, so t is the depth
        if (noisy) z += std::clamp(gauss(rng), -3.5, 3.5) * noise.sigma_m(best);
        raw = static_cast<std::uint16_t>(std::lround(std::clamp(z * scale, 0.0, 65535.0)));
        out.owner[v * K.width + u] = who;
      }
      std::memcpy(buf->data() + 2 * (static_cast<std::size_t>(v) * K.width + u), &raw, 2);
    }
  }
  out.depth.width = K.width;
  out.depth.height = K.height;
  out.depth.format = api::PixelFormat::kDepthU16;
  out.depth.depth_scale = scale;
  out.depth.step = static_cast<std::size_t>(K.width) * 2;
  out.depth.data = std::move(buf);
  return out;
}

/// Sets depth to 0 where `hole(u, v)` holds.
inline api::Image punch_holes(const api::Image& depth, const std::function<bool(int, int)>& hole) {
  auto buf = std::make_shared<std::vector<std::uint8_t>>(*depth.data);
  for (int v = 0; v < depth.height; ++v)
    for (int u = 0; u < depth.width; ++u)
      if (hole(u, v)) std::memset(buf->data() + v * depth.step + 2 * u, 0, 2);
  api::Image out = depth;
  out.data = std::move(buf);
  return out;
}

}  // namespace slam::planes::testing
