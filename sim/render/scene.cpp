#include "sim/render/scene.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace sim::render {

using Eigen::Vector2d;
using Eigen::Vector3d;
using slam::geometry::SE3;
using slam::geometry::SO3;

Vector3d Face::normal() const {
  return (vertices[1] - vertices[0]).cross(vertices[2] - vertices[0]).normalized();
}

Face Face::transformed(const SE3& T) const {
  Face f = *this;
  for (int i = 0; i < vertex_count; ++i) f.vertices[i] = T * vertices[i];
  const Eigen::Matrix3d R = T.rotation();
  f.tex_origin = T * tex_origin;
  f.tex_s = R * tex_s;
  f.tex_t = R * tex_t;
  return f;
}

namespace {

// Texels spanned by an edge: tiled (length / metres_per_texel) or fitted (the texture size).
double texels_along(const Vector3d& edge, double metres_per_texel, int texture_texels) {
  return metres_per_texel > 0.0 ? edge.norm() / metres_per_texel
                                : static_cast<double>(texture_texels);
}

}  // namespace

Face make_quad(const Vector3d& origin, const Vector3d& edge_u, const Vector3d& edge_v,
               const Material& material, SurfaceKind kind, const Eigen::Vector2i& texture_size,
               const std::optional<Vector3d>& tex_anchor) {
  Face f;
  f.vertices = {origin, origin + edge_u, origin + edge_u + edge_v, origin + edge_v};
  f.vertex_count = 4;
  f.tex_origin = tex_anchor.value_or(origin);
  // Dual basis of (edge_u, edge_v) in their plane, so that p = origin + a edge_u + b edge_v maps
  // to (s, t) = (a S, b T) also for a skewed parallelogram.
  const double uu = edge_u.dot(edge_u), uv = edge_u.dot(edge_v), vv = edge_v.dot(edge_v);
  const double det = uu * vv - uv * uv;
  if (det > 0.0) {
    const Vector3d u_dual = (vv * edge_u - uv * edge_v) / det;
    const Vector3d v_dual = (uu * edge_v - uv * edge_u) / det;
    f.tex_s = u_dual * texels_along(edge_u, material.metres_per_texel, texture_size.x());
    f.tex_t = v_dual * texels_along(edge_v, material.metres_per_texel, texture_size.y());
  }
  f.texture = material.texture;
  f.tint = material.tint;
  f.kind = kind;
  return f;
}

Face make_triangle(const Vector3d& a, const Vector3d& b, const Vector3d& c,
                   const Material& material, SurfaceKind kind,
                   const Eigen::Vector2i& texture_size) {
  Face f = make_quad(a, b - a, c - a, material, kind, texture_size);
  f.vertices = {a, b, c, c};
  f.vertex_count = 3;
  return f;
}

// ---------------------------------------------------------------------------------------------
// Motion

Motion Motion::constant_velocity(const Vector2d& start_xy, double heading_rad, double speed_mps,
                                 api::Time t_start) {
  Motion m;
  m.start_xy = start_xy;
  m.heading_rad = heading_rad;
  m.speed_mps = speed_mps;
  m.t_start = t_start;
  return m;
}

Motion Motion::accelerating(const Vector2d& start_xy, double heading_rad, double accel_mps2,
                            double max_speed_mps, api::Time t_start) {
  Motion m;
  m.start_xy = start_xy;
  m.heading_rad = heading_rad;
  m.accel_mps2 = accel_mps2;
  m.max_speed_mps = max_speed_mps;
  m.t_start = t_start;
  return m;
}

Motion Motion::appearing(const Vector2d& xy, double yaw_rad, api::Time t_appear) {
  Motion m;
  m.start_xy = xy;
  m.heading_rad = yaw_rad;
  m.t_start = t_appear;
  m.appear = t_appear;
  return m;
}

bool Motion::present(api::Time t) const {
  if (appear && t < *appear) return false;
  if (vanish && t >= *vanish) return false;
  return true;
}

namespace {
// Time (s) after t_start at which the speed saturates (at max_speed or at 0), and that speed.
std::pair<double, double> saturation(const Motion& m) {
  const double v0 = std::clamp(m.speed_mps, 0.0, m.max_speed_mps);
  if (m.accel_mps2 > 0.0) return {(m.max_speed_mps - v0) / m.accel_mps2, m.max_speed_mps};
  if (m.accel_mps2 < 0.0) return {v0 / -m.accel_mps2, 0.0};
  return {std::numeric_limits<double>::infinity(), v0};
}
}  // namespace

double Motion::distance_at(api::Time t) const {
  const double tau = api::seconds_between(t, t_start);
  if (tau <= 0.0) return 0.0;
  const double v0 = std::clamp(speed_mps, 0.0, max_speed_mps);
  const auto [t_sat, v_sat] = saturation(*this);
  double d;
  if (tau <= t_sat) {
    d = v0 * tau + 0.5 * accel_mps2 * tau * tau;
  } else {
    d = v0 * t_sat + 0.5 * accel_mps2 * t_sat * t_sat + v_sat * (tau - t_sat);
  }
  return std::min(d, max_distance_m);
}

double Motion::speed_at(api::Time t) const {
  const double tau = api::seconds_between(t, t_start);
  if (tau <= 0.0) return 0.0;
  if (distance_at(t) >= max_distance_m) return 0.0;
  const double v0 = std::clamp(speed_mps, 0.0, max_speed_mps);
  const auto [t_sat, v_sat] = saturation(*this);
  return tau <= t_sat ? v0 + accel_mps2 * tau : v_sat;
}

SE3 Motion::T_world_object(api::Time t) const {
  const double d = distance_at(t);
  const Vector2d dir(std::cos(heading_rad), std::sin(heading_rad));
  const Vector2d xy = start_xy + d * dir;
  return SE3(SO3::exp(Vector3d(0, 0, heading_rad)), Vector3d(xy.x(), xy.y(), z_m));
}

// ---------------------------------------------------------------------------------------------
// Scene

TextureId Scene::add_texture(Texture texture) {
  textures_.push_back(std::move(texture));
  return static_cast<TextureId>(textures_.size() - 1);
}

Face Scene::quad(const Vector3d& origin, const Vector3d& edge_u, const Vector3d& edge_v,
                 const Material& material, SurfaceKind kind,
                 const std::optional<Vector3d>& tex_anchor) const {
  const Texture& tex = texture(material.texture);
  return make_quad(origin, edge_u, edge_v, material, kind, {tex.width(), tex.height()}, tex_anchor);
}

Face Scene::triangle(const Vector3d& a, const Vector3d& b, const Vector3d& c,
                     const Material& material, SurfaceKind kind) const {
  const Texture& tex = texture(material.texture);
  return make_triangle(a, b, c, material, kind, {tex.width(), tex.height()});
}

void Scene::validate(const Object& object) const {
  for (const Face& f : object.faces) {
    if (f.texture >= textures_.size()) {
      throw std::invalid_argument("scene: object '" + object.name + "' uses unknown texture " +
                                  std::to_string(f.texture));
    }
    if (f.vertex_count < 3 || f.vertex_count > 4) {
      throw std::invalid_argument("scene: object '" + object.name + "' has a face with " +
                                  std::to_string(f.vertex_count) + " vertices");
    }
    const Vector3d n = (f.vertices[1] - f.vertices[0]).cross(f.vertices[2] - f.vertices[0]);
    if (!(n.norm() > 1e-12)) {
      throw std::invalid_argument("scene: object '" + object.name + "' has a degenerate face");
    }
  }
}

ObjectId Scene::add_static(Object object) {
  validate(object);
  const auto id = static_cast<ObjectId>(objects_.size());
  for (Face& f : object.faces) {
    f.object = id;
    static_faces_.push_back(f);
  }
  objects_.push_back({std::move(object), std::nullopt});
  return id;
}

ObjectId Scene::add_dynamic(Object object, const Motion& motion) {
  validate(object);
  const auto id = static_cast<ObjectId>(objects_.size());
  for (Face& f : object.faces) f.object = id;
  objects_.push_back({std::move(object), motion});
  return id;
}

const Motion* Scene::motion(ObjectId id) const {
  const Entry& e = objects_.at(id);
  return e.motion ? &*e.motion : nullptr;
}

bool Scene::present(ObjectId id, api::Time t) const {
  const Entry& e = objects_.at(id);
  return !e.motion || e.motion->present(t);
}

SE3 Scene::T_world_object(ObjectId id, api::Time t) const {
  const Entry& e = objects_.at(id);
  return e.motion ? e.motion->T_world_object(t) : SE3();
}

void Scene::collect_faces(api::Time t, std::vector<Face>& out) const {
  out.insert(out.end(), static_faces_.begin(), static_faces_.end());
  for (const Entry& e : objects_) {
    if (!e.motion || !e.motion->present(t)) continue;
    const SE3 T = e.motion->T_world_object(t);
    for (const Face& f : e.object.faces) out.push_back(f.transformed(T));
  }
}

std::vector<Footprint> Scene::footprints_at(api::Time t) const {
  std::vector<Footprint> out;
  for (std::size_t i = 0; i < objects_.size(); ++i) {
    const Entry& e = objects_[i];
    if (e.object.footprint.empty()) continue;
    Footprint fp;
    fp.object = static_cast<ObjectId>(i);
    fp.dynamic = e.motion.has_value();
    if (!e.motion) {
      fp.polygon = e.object.footprint;
    } else {
      if (!e.motion->present(t)) continue;
      const SE3 T = e.motion->T_world_object(t);
      for (const Vector2d& p : e.object.footprint) {
        fp.polygon.push_back((T * Vector3d(p.x(), p.y(), 0.0)).head<2>());
      }
    }
    out.push_back(std::move(fp));
  }
  return out;
}

namespace {

double cross2(const Vector2d& a, const Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

double point_segment_distance(const Vector2d& p, const Vector2d& a, const Vector2d& b) {
  const Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double s = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + s * ab - p).norm();
}

// Even-odd point in polygon (works for convex and simple polygons).
bool inside(const Vector2d& p, std::span<const Vector2d> poly) {
  bool in = false;
  for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Vector2d& a = poly[i];
    const Vector2d& b = poly[j];
    if ((a.y() > p.y()) != (b.y() > p.y())) {
      const double x = a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
      if (p.x() < x) in = !in;
    }
  }
  return in;
}

double polygon_distance(const Vector2d& p, std::span<const Vector2d> poly) {
  if (poly.size() >= 3 && inside(p, poly)) return 0.0;
  double d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < poly.size(); ++i) {
    d = std::min(d, point_segment_distance(p, poly[i], poly[(i + 1) % poly.size()]));
  }
  return d;
}

bool segments_intersect(const Vector2d& a, const Vector2d& b, const Vector2d& c,
                        const Vector2d& d) {
  const double d1 = cross2(b - a, c - a), d2 = cross2(b - a, d - a);
  const double d3 = cross2(d - c, a - c), d4 = cross2(d - c, b - c);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) {
    return true;
  }
  auto on = [](const Vector2d& p, const Vector2d& q, const Vector2d& r, double cr) {
    return cr == 0.0 && std::min(p.x(), q.x()) <= r.x() && r.x() <= std::max(p.x(), q.x()) &&
           std::min(p.y(), q.y()) <= r.y() && r.y() <= std::max(p.y(), q.y());
  };
  return on(a, b, c, d1) || on(a, b, d, d2) || on(c, d, a, d3) || on(c, d, b, d4);
}

bool polygons_overlap(std::span<const Vector2d> p, std::span<const Vector2d> q) {
  for (std::size_t i = 0; i < p.size(); ++i)
    for (std::size_t j = 0; j < q.size(); ++j)
      if (segments_intersect(p[i], p[(i + 1) % p.size()], q[j], q[(j + 1) % q.size()])) return true;
  if (!p.empty() && q.size() >= 3 && inside(p[0], q)) return true;
  if (!q.empty() && p.size() >= 3 && inside(q[0], p)) return true;
  return false;
}

}  // namespace

double Scene::clearance(const Vector2d& xy, api::Time t) const {
  double d = std::numeric_limits<double>::infinity();
  for (const Footprint& fp : footprints_at(t)) d = std::min(d, polygon_distance(xy, fp.polygon));
  return d;
}

bool Scene::collides(const Vector2d& centre_xy, double radius_m, api::Time t) const {
  return clearance(centre_xy, t) <= radius_m;
}

bool Scene::collides(std::span<const Vector2d> polygon_xy, api::Time t) const {
  if (polygon_xy.empty()) return false;
  for (const Footprint& fp : footprints_at(t)) {
    if (polygons_overlap(polygon_xy, fp.polygon)) return true;
  }
  return false;
}

std::optional<double> Scene::ground_height(const Vector2d& xy) const {
  std::optional<double> best;
  std::array<Vector2d, 4> poly;
  for (const Face& f : static_faces_) {
    if (f.kind != SurfaceKind::kGround) continue;
    const Vector3d n = f.normal();
    if (std::abs(n.z()) < 1e-6) continue;  // vertical: no height
    for (int i = 0; i < f.vertex_count; ++i) poly[i] = f.vertices[i].head<2>();
    if (!inside(xy, std::span<const Vector2d>(poly.data(), f.vertex_count))) continue;
    // Plane n . (p - v0) = 0 solved for z.
    const Vector3d& v0 = f.vertices[0];
    const double z = v0.z() - (n.x() * (xy.x() - v0.x()) + n.y() * (xy.y() - v0.y())) / n.z();
    if (!best || z > *best) best = z;
  }
  return best;
}

Eigen::AlignedBox2d Scene::bounds() const {
  Eigen::AlignedBox2d box;
  for (const Face& f : static_faces_)
    for (int i = 0; i < f.vertex_count; ++i) box.extend(f.vertices[i].head<2>());
  return box;
}

}  // namespace sim::render
