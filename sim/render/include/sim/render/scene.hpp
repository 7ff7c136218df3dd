#pragma once
/// @file
/// The simulated world: textured planar faces grouped into objects, static or moving, in a world
/// frame with z up and the floor at z = 0. Geometry queries for the robot and the navigation bench
/// (2D clearance and collision against obstacle footprints, drivable ground height).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "api/time.hpp"
#include "sim/render/texture.hpp"
#include "slam/geometry/se3.hpp"

namespace sim::render {

using TextureId = std::uint32_t;
using ObjectId = std::uint32_t;
/// "No object": the label of pixels that see nothing.
inline constexpr ObjectId kNoObject = std::numeric_limits<ObjectId>::max();

/// What a face is, for collision and ground queries (rendering treats all kinds alike).
enum class SurfaceKind : std::uint8_t {
  kGround,   ///< drivable: floor, road, pavement, ramp (Scene::ground_height looks at these)
  kWall,     ///< walls and building faces
  kCeiling,  ///< ceilings and roofs
  kObject,   ///< furniture, obstacles, people, cars
  kDecal,    ///< flat detail a few mm in front of another surface: posters, trims, markings
};

/// How a face is textured.
struct Material {
  TextureId texture = 0;
  /// Texture scale (m per level-0 texel); 0 stretches the texture exactly once over the face.
  double metres_per_texel = 0.01;
  /// Colour multiplier per channel (1 = texture as is).
  Eigen::Vector3f tint = Eigen::Vector3f::Ones();
};

/// A planar convex polygon (triangle or parallelogram) with an affine texture mapping:
/// texel coordinates s = tex_s . (p - tex_origin), t = tex_t . (p - tex_origin).
/// Faces are two-sided.
struct Face {
  std::array<Eigen::Vector3d, 4> vertices;  ///< world (or object) frame (m), in polygon order
  int vertex_count = 4;                     ///< 3 or 4
  Eigen::Vector3d tex_origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d tex_s = Eigen::Vector3d::Zero();  ///< texels per metre along the column axis
  Eigen::Vector3d tex_t = Eigen::Vector3d::Zero();  ///< texels per metre along the row axis
  TextureId texture = 0;
  Eigen::Vector3f tint = Eigen::Vector3f::Ones();
  SurfaceKind kind = SurfaceKind::kObject;
  ObjectId object = kNoObject;  ///< set by Scene::add_static / add_dynamic

  /// Unit normal (v1 - v0) x (v2 - v0), normalized.
  Eigen::Vector3d normal() const;
  /// The face moved by T (vertices and texture mapping).
  Face transformed(const slam::geometry::SE3& T) const;
};

/// A parallelogram face origin, origin + edge_u, origin + edge_u + edge_v, origin + edge_v.
/// Texel (0, 0) (the top-left of the texture image) sits at `tex_anchor` (default: origin);
/// texture columns run along edge_u, rows along edge_v. `texture_size` (texels) is needed when
/// material.metres_per_texel == 0 (fit once).
Face make_quad(const Eigen::Vector3d& origin, const Eigen::Vector3d& edge_u,
               const Eigen::Vector3d& edge_v, const Material& material, SurfaceKind kind,
               const Eigen::Vector2i& texture_size,
               const std::optional<Eigen::Vector3d>& tex_anchor = std::nullopt);

/// A triangle a, b, c textured like the quad (a, b - a, c - a): columns along b - a.
Face make_triangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                   const Material& material, SurfaceKind kind, const Eigen::Vector2i& texture_size);

/// A group of faces that moves as one, with its obstacle footprint.
struct Object {
  std::string name;
  std::vector<Face> faces;  ///< world frame (static objects) or object frame (dynamic ones)
  /// Convex polygon in the xy plane of the same frame (m), counter-clockwise or clockwise; empty
  /// when the object is no obstacle. The builders give a footprint to everything whose top is
  /// more than 5 cm above the floor and whose bottom is below 2 m (so floors, ramps, ceilings,
  /// lintels over doorways, posters and markings have none).
  std::vector<Eigen::Vector2d> footprint;
};

/// Piecewise motion along a straight line: the object waits at `start_xy` until `t_start`, then
/// moves along `heading_rad` with speed v(tau) = clamp(speed + accel * tau, 0, max_speed), and
/// stops after `max_distance_m`. Present only in [appear, vanish). The object's x axis points
/// along the heading (yaw = heading_rad); its frame origin is on the ground (z = `z_m`).
struct Motion {
  Eigen::Vector2d start_xy = Eigen::Vector2d::Zero();  ///< position at t_start (m, world)
  double heading_rad = 0.0;  ///< direction of travel and yaw of the object (rad, from +x)
  double z_m = 0.0;          ///< height of the object frame (m)
  api::Time t_start;         ///< motion starts (before: waits at start)
  double speed_mps = 0.0;    ///< speed at t_start (m/s)
  double accel_mps2 = 0.0;   ///< constant acceleration (m/s^2); negative brakes to a stop
  double max_speed_mps = std::numeric_limits<double>::infinity();     ///< speed cap (m/s)
  double max_distance_m = std::numeric_limits<double>::infinity();    ///< stops after (m)
  std::optional<api::Time> appear;  ///< absent before this time (default: always present)
  std::optional<api::Time> vanish;  ///< absent from this time on (default: never vanishes)

  /// A person walking a straight line at constant speed.
  static Motion constant_velocity(const Eigen::Vector2d& start_xy, double heading_rad,
                                  double speed_mps, api::Time t_start);
  /// A car starting at rest at t_start and accelerating up to max_speed.
  static Motion accelerating(const Eigen::Vector2d& start_xy, double heading_rad,
                             double accel_mps2, double max_speed_mps, api::Time t_start);
  /// Something that pops into existence at t_appear and then stays still.
  static Motion appearing(const Eigen::Vector2d& xy, double yaw_rad, api::Time t_appear);

  bool present(api::Time t) const;
  /// Distance travelled since t_start (m); 0 before.
  double distance_at(api::Time t) const;
  /// Speed (m/s) at t.
  double speed_at(api::Time t) const;
  /// T_world_object at t (also defined when absent).
  slam::geometry::SE3 T_world_object(api::Time t) const;
};

/// Light and background. Faces are shaded flat by a directional light plus ambient, plus a
/// per-pixel "headlight" term (a light at the camera, cosine and distance falloff) so that large
/// planes are not flat; see docs/simulator-rendering.md.
struct Lighting {
  Eigen::Vector3d to_light_world = Eigen::Vector3d(0.3, 0.2, 1.0).normalized();  ///< unit
  float ambient = 0.50f;        ///< constant term
  float diffuse = 0.40f;        ///< directional Lambert term
  float headlight = 0.25f;      ///< camera light term at distance 0
  float headlight_range_m = 5.0f;  ///< distance at which the camera light halves (m)
  Rgb sky_zenith = {110, 150, 210};   ///< background colour looking up
  Rgb sky_horizon = {200, 215, 230};  ///< background colour at and below the horizon
};

/// An obstacle footprint at a time, in world xy.
struct Footprint {
  ObjectId object = kNoObject;
  bool dynamic = false;
  std::vector<Eigen::Vector2d> polygon;  ///< convex, world xy (m)
};

/// The world: textures, objects, lighting. A value type (copyable, movable); queries are const and
/// safe to call from several threads at once.
class Scene {
 public:
  TextureId add_texture(Texture texture);
  const Texture& texture(TextureId id) const { return textures_.at(id); }
  std::size_t texture_count() const { return textures_.size(); }

  /// A quad with `material`, resolving its texture size (see make_quad).
  Face quad(const Eigen::Vector3d& origin, const Eigen::Vector3d& edge_u,
            const Eigen::Vector3d& edge_v, const Material& material, SurfaceKind kind,
            const std::optional<Eigen::Vector3d>& tex_anchor = std::nullopt) const;
  /// A triangle with `material` (see make_triangle).
  Face triangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                const Material& material, SurfaceKind kind) const;

  /// Adds an object fixed in the world (faces and footprint in world coordinates).
  /// Throws std::invalid_argument on a face with an unknown texture or a degenerate polygon.
  ObjectId add_static(Object object);
  /// Adds a moving object (faces and footprint in the object frame, x forward, z up, origin on
  /// the ground).
  ObjectId add_dynamic(Object object, const Motion& motion);

  std::size_t object_count() const { return objects_.size(); }
  const Object& object(ObjectId id) const { return objects_.at(id).object; }
  /// The motion of a dynamic object, nullptr for a static one.
  const Motion* motion(ObjectId id) const;
  /// Whether the object exists at t (static objects always do).
  bool present(ObjectId id, api::Time t) const;
  /// T_world_object at t (identity for static objects).
  slam::geometry::SE3 T_world_object(ObjectId id, api::Time t) const;

  /// Appends every face present at t, in world coordinates, to `out`.
  void collect_faces(api::Time t, std::vector<Face>& out) const;
  /// Number of faces of static objects.
  std::size_t static_face_count() const { return static_faces_.size(); }

  /// Obstacle footprints present at t.
  std::vector<Footprint> footprints_at(api::Time t) const;
  /// Distance (m) from xy to the nearest obstacle footprint present at t; 0 inside one;
  /// +infinity when there is none.
  double clearance(const Eigen::Vector2d& xy, api::Time t) const;
  /// Whether a disc touches or overlaps an obstacle footprint present at t.
  bool collides(const Eigen::Vector2d& centre_xy, double radius_m, api::Time t) const;
  /// Whether a simple polygon (world xy, m) overlaps an obstacle footprint present at t.
  bool collides(std::span<const Eigen::Vector2d> polygon_xy, api::Time t) const;

  /// Height (m) of the highest static drivable surface (SurfaceKind::kGround) above xy, nullopt
  /// when there is none (off the map). The robot simulation rides on it (ramps).
  std::optional<double> ground_height(const Eigen::Vector2d& xy) const;

  /// xy bounds of all static faces (m).
  Eigen::AlignedBox2d bounds() const;

  Lighting& lighting() { return lighting_; }
  const Lighting& lighting() const { return lighting_; }

 private:
  struct Entry {
    Object object;
    std::optional<Motion> motion;
  };
  void validate(const Object& object) const;

  std::vector<Texture> textures_;
  std::vector<Entry> objects_;
  std::vector<Face> static_faces_;  // flattened copy of the static objects' faces, world frame
  Lighting lighting_;
};

}  // namespace sim::render
