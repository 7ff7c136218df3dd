#pragma once
// Helpers of the sim_render tests: tiny scenes, a reference ray caster, image access.

#include <Eigen/Core>
#include <cstdint>
#include <cstring>
#include <optional>
#include <vector>

#include "sim/render/renderer.hpp"
#include "sim/render/scene.hpp"

namespace sim::render::testing {

inline TextureId solid_texture(Scene& scene, Rgb colour) {
  TextureSpec spec;
  spec.kind = TextureKind::kSolid;
  spec.color = colour;
  return scene.add_texture(make_texture(spec));
}

/// A static object made of one parallelogram.
inline ObjectId add_quad(Scene& scene, const Eigen::Vector3d& origin, const Eigen::Vector3d& u,
                         const Eigen::Vector3d& v, TextureId tex,
                         SurfaceKind kind = SurfaceKind::kWall) {
  Material m;
  m.texture = tex;
  m.metres_per_texel = 0.05;
  Object o;
  o.name = "quad";
  o.faces.push_back(scene.quad(origin, u, v, m, kind));
  return scene.add_static(std::move(o));
}

/// Depth in metres of pixel (u, v) of a kDepthU16 image (0 = none).
inline double depth_m(const api::Image& depth, int u, int v) {
  std::uint16_t q;
  std::memcpy(&q, depth.data->data() + static_cast<std::size_t>(v) * depth.step + 2 * u, 2);
  return q / depth.depth_scale;
}

inline std::uint16_t depth_units(const api::Image& depth, int u, int v) {
  std::uint16_t q;
  std::memcpy(&q, depth.data->data() + static_cast<std::size_t>(v) * depth.step + 2 * u, 2);
  return q;
}

/// Nearest face hit by the ray through pixel (u, v): camera z and object, by brute force.
struct Hit {
  double z = 0.0;
  ObjectId object = kNoObject;
  double incidence_deg = 0.0;
};

inline std::optional<Hit> ray_cast(const Scene& scene, api::Time t,
                                   const slam::geometry::SE3& T_world_camera,
                                   const api::CameraIntrinsics& k, double u, double v,
                                   double near = 0.05) {
  std::vector<Face> faces;
  scene.collect_faces(t, faces);
  const Eigen::Vector3d rc((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
  const Eigen::Vector3d rw = T_world_camera.rotation() * rc;
  const Eigen::Vector3d c = T_world_camera.translation();
  std::optional<Hit> best;
  for (const Face& f : faces) {
    const Eigen::Vector3d n = f.normal();
    const double denom = n.dot(rw);
    if (std::abs(denom) < 1e-12) continue;
    const double z = n.dot(f.vertices[0] - c) / denom;  // camera z, since rc.z() == 1
    if (z < near) continue;
    const Eigen::Vector3d p = c + z * rw;
    bool inside = true;
    for (int i = 0; i < f.vertex_count && inside; ++i) {
      const Eigen::Vector3d& a = f.vertices[i];
      const Eigen::Vector3d& b = f.vertices[(i + 1) % f.vertex_count];
      inside = (b - a).cross(p - a).dot(n) >= 0.0;
    }
    if (!inside) continue;
    if (!best || z < best->z) {
      const double cos_inc = std::abs(denom) / rw.norm();
      best = Hit{z, f.object, std::acos(std::min(1.0, cos_inc)) * 180.0 / 3.14159265358979323846};
    }
  }
  return best;
}

}  // namespace sim::render::testing
