#include "sim/render/scene_builder.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sim::render {

using Eigen::AlignedBox2d;
using Eigen::Vector2d;
using Eigen::Vector3d;

namespace {

constexpr double kDecalOffset = 0.005;  // m in front of the surface a decal sits on
constexpr double kObstacleMinTop = 0.05;
constexpr double kObstacleMaxBottom = 2.0;

Vector3d xyz(const Vector2d& p, double z) { return {p.x(), p.y(), z}; }
Vector2d rot(double yaw, const Vector2d& p) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * p.x() - s * p.y(), s * p.x() + c * p.y()};
}
Vector2d left_of(const Vector2d& dir) { return {-dir.y(), dir.x()}; }

// A vertical rectangle over the ground segment a-b from z0 to z1, seen from the side `outward`
// points to: texture columns run to the viewer's right, rows downwards from z1.
Face vertical_face(const Scene& scene, Vector2d a, Vector2d b, double z0, double z1,
                   const Vector2d& outward, const Material& material, SurfaceKind kind,
                   const std::optional<Vector3d>& anchor = std::nullopt) {
  // Viewer looks along -outward; their right is (-outward) x z = (-o.y, o.x) rotated: (-(o.y), ...)
  const Vector2d right(-outward.y(), outward.x());
  // (-o) x z = (-o.y * 1 - 0, 0 - (-o.x) * 1) = (-o.y, o.x)
  if ((b - a).dot(right) < 0.0) std::swap(a, b);
  return scene.quad(xyz(a, z1), xyz(b - a, 0.0), Vector3d(0, 0, z0 - z1), material, kind, anchor);
}

// Horizontal rectangle: corner + edge_u (columns) + edge_v (rows) at height z.
Face horizontal_face(const Scene& scene, const Vector2d& corner, const Vector2d& edge_u,
                     const Vector2d& edge_v, double z, const Material& material, SurfaceKind kind,
                     const std::optional<Vector3d>& anchor = std::nullopt) {
  return scene.quad(xyz(corner, z), xyz(edge_u, 0.0), xyz(edge_v, 0.0), material, kind, anchor);
}

struct BoxMaterials {
  Material front, left, back, right, top, bottom;  // front = +x of the box frame
};

BoxMaterials uniform(const Material& sides, const Material& top) {
  return {sides, sides, sides, sides, top, top};
}

// Faces of a box (length along yaw, width, height) at centre_xy, bottom at z0. Tiled textures are
// anchored per face (top-left corner) so sides look alike.
std::vector<Face> box_faces(const Scene& scene, const Vector2d& centre, const Vector3d& size,
                            double yaw, const BoxMaterials& m, double z0, SurfaceKind kind,
                            bool with_bottom) {
  const double hx = size.x() / 2, hy = size.y() / 2, z1 = z0 + size.z();
  const Vector2d ex = rot(yaw, {1, 0}), ey = rot(yaw, {0, 1});
  const Vector2d c00 = centre - hx * ex - hy * ey, c10 = centre + hx * ex - hy * ey;
  const Vector2d c11 = centre + hx * ex + hy * ey, c01 = centre - hx * ex + hy * ey;
  std::vector<Face> faces;
  faces.push_back(vertical_face(scene, c10, c11, z0, z1, ex, m.front, kind));
  faces.push_back(vertical_face(scene, c11, c01, z0, z1, ey, m.left, kind));
  faces.push_back(vertical_face(scene, c01, c00, z0, z1, -ex, m.back, kind));
  faces.push_back(vertical_face(scene, c00, c10, z0, z1, -ey, m.right, kind));
  faces.push_back(horizontal_face(scene, c01, c11 - c01, c00 - c01, z1, m.top, kind));
  if (with_bottom) faces.push_back(horizontal_face(scene, c00, c10 - c00, c01 - c00, z0, m.bottom, kind));
  return faces;
}

std::vector<Vector2d> box_footprint(const Vector2d& centre, const Vector2d& size, double yaw) {
  const double hx = size.x() / 2, hy = size.y() / 2;
  return {centre + rot(yaw, {-hx, -hy}), centre + rot(yaw, {hx, -hy}), centre + rot(yaw, {hx, hy}),
          centre + rot(yaw, {-hx, hy})};
}

bool is_obstacle(double z_bottom, double z_top) {
  return z_top > kObstacleMinTop && z_bottom < kObstacleMaxBottom;
}

}  // namespace

SceneBuilder::SceneBuilder(SurfaceStyle style, std::uint64_t seed)
    : SceneBuilder(Scene(), style, seed) {}

SceneBuilder::SceneBuilder(Scene scene, SurfaceStyle style, std::uint64_t seed)
    : style_(style), seed_(seed), rng_(hash_combine(seed, 0xB011D)), scene_(std::move(scene)) {}

Material SceneBuilder::material(Role role, int variant) {
  const auto key = std::make_pair(static_cast<int>(role), variant);
  if (auto it = materials_.find(key); it != materials_.end()) return it->second;
  Material m;
  Texture tex = generate(role, variant, m);
  m.texture = scene_.add_texture(std::move(tex));
  materials_.emplace(key, m);
  return m;
}

Texture SceneBuilder::generate(Role role, int variant, Material& m) {
  TextureSpec spec;
  spec.seed = hash_combine(hash_combine(seed_, static_cast<std::uint64_t>(role) + 100),
                           static_cast<std::uint64_t>(variant));
  const bool sparse = style_ == SurfaceStyle::kSparse;
  const bool outdoor = style_ == SurfaceStyle::kOutdoor;
  auto solid = [&](Rgb c) {
    spec.kind = TextureKind::kSolid;
    spec.color = c;
    m.metres_per_texel = 0.05;
  };
  auto plain = [&](TextureKind kind, Rgb c, double mpt) {
    spec.kind = kind;
    spec.color = c;
    spec.use_color = true;
    m.metres_per_texel = mpt;
  };
  auto kind = [&](TextureKind k, double mpt) {
    spec.kind = k;
    m.metres_per_texel = mpt;
  };
  // Muted furniture colours for the sparse style.
  static constexpr std::array<Rgb, 5> kPlainFurniture = {
      {{170, 160, 145}, {120, 125, 135}, {200, 195, 185}, {150, 120, 95}, {95, 100, 95}}};
  switch (role) {
    case Role::kFloor:
      if (sparse) plain(TextureKind::kPlainFloor, {150, 142, 128}, 0.02);
      else if (outdoor) kind(TextureKind::kPavement, 0.5 / 64);
      else kind(TextureKind::kFloorTiles, 0.30 / 64);
      break;
    case Role::kWall:
      if (sparse) plain(TextureKind::kPlainWall, {226, 222, 214}, 0.02);
      else if (outdoor) kind(TextureKind::kFacade, 3.5 / 128);
      else {
        switch (variant % 3) {
          case 0: kind(TextureKind::kWallpaper, 0.004); break;
          case 1: kind(TextureKind::kPaintedWall, 0.006); break;
          default: kind(TextureKind::kBrick, 0.24 / 64); break;
        }
      }
      break;
    case Role::kCeiling:
      if (sparse) plain(TextureKind::kPlainWall, {238, 238, 235}, 0.02);
      else kind(TextureKind::kCeilingTiles, 0.6 / 64);
      break;
    case Role::kCeilingLamp:
      solid({255, 253, 240});
      m.tint = Eigen::Vector3f::Constant(1.3f);
      break;
    case Role::kPoster: kind(TextureKind::kPoster, 0.0); break;
    case Role::kShelf:
      if (sparse) {
        plain(TextureKind::kPlainWall, kPlainFurniture[static_cast<std::size_t>(variant) % 5], 0.02);
      } else {
        kind(TextureKind::kBookshelf, 0.0);
      }
      break;
    case Role::kFurniture:
      if (sparse) {
        plain(TextureKind::kPlainWall, kPlainFurniture[static_cast<std::size_t>(variant) % 5], 0.02);
      } else {
        kind(TextureKind::kWood, 0.004);
      }
      break;
    case Role::kDoor:
      spec.kind = TextureKind::kDoor;
      spec.use_color = sparse;  // plain painted door
      m.metres_per_texel = 0.0;
      break;
    case Role::kDoorFrame: solid(sparse ? Rgb{85, 85, 90} : Rgb{245, 245, 240}); break;
    case Role::kSkirting: solid(sparse ? Rgb{120, 118, 115} : Rgb{120, 90, 60}); break;
    case Role::kFacade: kind(TextureKind::kFacade, 3.5 / 128); break;
    case Role::kRoof: kind(TextureKind::kConcrete, 0.03); break;
    case Role::kAsphalt: kind(TextureKind::kAsphalt, 0.01); break;
    case Role::kPavement: kind(TextureKind::kPavement, 0.5 / 64); break;
    case Role::kCurb: kind(TextureKind::kConcrete, 0.004); break;
    case Role::kLaneMarking: solid({235, 235, 228}); break;
    case Role::kGrass: kind(TextureKind::kGrass, 0.01); break;
    case Role::kSnow: kind(TextureKind::kSnow, 0.02); break;
    case Role::kCardboard: kind(TextureKind::kCardboard, 0.0); break;
    case Role::kFoliage: kind(TextureKind::kFoliage, 0.012); break;
    case Role::kTrunk:
      kind(TextureKind::kWood, 0.003);
      m.tint = Eigen::Vector3f(0.6f, 0.5f, 0.45f);
      break;
    case Role::kMetal: solid({95, 100, 105}); break;
    case Role::kRampDeck: kind(TextureKind::kRampDeck, 1.6 / 256); break;
    case Role::kRetainingWall: kind(TextureKind::kBrick, 0.24 / 64); break;
    case Role::kParapet: kind(TextureKind::kConcrete, 0.008); break;
    case Role::kPavers:  // small sandstone-coloured slabs
      kind(TextureKind::kPavement, 0.3 / 64);
      m.tint = Eigen::Vector3f(1.08f, 0.98f, 0.84f);
      break;
  }
  return make_texture(spec);
}

ObjectId SceneBuilder::add_faces(std::string name, std::vector<Face> faces,
                                 std::vector<Vector2d> footprint) {
  Object o;
  o.name = std::move(name);
  o.faces = std::move(faces);
  o.footprint = std::move(footprint);
  return scene_.add_static(std::move(o));
}

ObjectId SceneBuilder::add_ground(const AlignedBox2d& area, Role role, double z_m) {
  const Material m = material(role);
  const Vector2d lo = area.min(), hi = area.max();
  // Rows along -y so that the texture is upright seen from above with north up.
  Face f = horizontal_face(scene_, Vector2d(lo.x(), hi.y()), Vector2d(hi.x() - lo.x(), 0),
                           Vector2d(0, lo.y() - hi.y()), z_m, m, SurfaceKind::kGround,
                           Vector3d(0, 0, z_m));
  return add_faces("ground", {f}, {});
}

ObjectId SceneBuilder::add_ceiling(const AlignedBox2d& area, double height_m) {
  const Material m = material(Role::kCeiling);
  const Material lamp = material(Role::kCeilingLamp);
  const Vector2d lo = area.min(), hi = area.max();
  std::vector<Face> faces;
  faces.push_back(horizontal_face(scene_, lo, Vector2d(hi.x() - lo.x(), 0),
                                  Vector2d(0, hi.y() - lo.y()), height_m, m, SurfaceKind::kCeiling,
                                  Vector3d(0, 0, height_m)));
  // Lamp panels on a 2.5 m grid, 1.2 x 0.3 m.
  for (double x = lo.x() + 1.25; x + 0.6 < hi.x(); x += 2.5) {
    for (double y = lo.y() + 1.25; y + 0.15 < hi.y(); y += 2.5) {
      faces.push_back(horizontal_face(scene_, Vector2d(x - 0.6, y - 0.15), Vector2d(1.2, 0),
                                      Vector2d(0, 0.3), height_m - kDecalOffset, lamp,
                                      SurfaceKind::kDecal));
    }
  }
  return add_faces("ceiling", std::move(faces), {});
}

void SceneBuilder::add_wall(const Vector2d& a, const Vector2d& b, const WallOptions& o) {
  const double length = (b - a).norm();
  if (!(length > 1e-6)) return;
  const Vector2d dir = (b - a) / length;
  const Vector2d nl = left_of(dir);
  const double t = o.thickness_m, H = o.height_m;
  const double centre_off = o.side == WallSide::kCentred ? 0.0 : (o.side == WallSide::kLeft ? t / 2 : -t / 2);
  const double left_off = centre_off + t / 2, right_off = centre_off - t / 2;
  const Material wall = material(Role::kWall, o.material_variant);
  const Material frame = material(Role::kDoorFrame);
  const Vector3d left_anchor = xyz(a + nl * left_off, H);
  const Vector3d right_anchor = xyz(a + nl * right_off, H);
  auto at = [&](double s, double off) -> Vector2d { return a + dir * s + nl * off; };

  std::vector<Opening> openings = o.openings;
  std::sort(openings.begin(), openings.end(),
            [](const Opening& x, const Opening& y) { return x.centre_m < y.centre_m; });
  // Solid intervals and, for each end, whether it borders an opening.
  struct Piece {
    double s0, s1;
    bool open0, open1;
  };
  std::vector<Piece> pieces;
  double cursor = 0.0;
  bool open_before = false;
  for (const Opening& op : openings) {
    const double g0 = std::clamp(op.centre_m - op.width_m / 2, 0.0, length);
    const double g1 = std::clamp(op.centre_m + op.width_m / 2, 0.0, length);
    if (g0 > cursor + 1e-6) pieces.push_back({cursor, g0, open_before, true});
    cursor = std::max(cursor, g1);
    open_before = true;
  }
  if (length > cursor + 1e-6) pieces.push_back({cursor, length, open_before, false});

  for (const Piece& p : pieces) {
    std::vector<Face> faces;
    const Vector2d l0 = at(p.s0, left_off), l1 = at(p.s1, left_off);
    const Vector2d r0 = at(p.s0, right_off), r1 = at(p.s1, right_off);
    faces.push_back(vertical_face(scene_, l0, l1, 0.0, H, nl, wall, SurfaceKind::kWall, left_anchor));
    faces.push_back(vertical_face(scene_, r0, r1, 0.0, H, -nl, wall, SurfaceKind::kWall, right_anchor));
    faces.push_back(vertical_face(scene_, r0, l0, 0.0, H, -dir, p.open0 ? frame : wall, SurfaceKind::kWall));
    faces.push_back(vertical_face(scene_, r1, l1, 0.0, H, dir, p.open1 ? frame : wall, SurfaceKind::kWall));
    faces.push_back(horizontal_face(scene_, r0, l0 - r0, r1 - r0, H, wall, SurfaceKind::kWall));
    add_faces("wall", std::move(faces), {l0, l1, r1, r0});
  }
  // Lintels above the openings.
  for (const Opening& op : openings) {
    if (op.height_m >= H) continue;
    const double g0 = std::clamp(op.centre_m - op.width_m / 2, 0.0, length);
    const double g1 = std::clamp(op.centre_m + op.width_m / 2, 0.0, length);
    if (g1 <= g0) continue;
    const Vector2d l0 = at(g0, left_off), l1 = at(g1, left_off);
    const Vector2d r0 = at(g0, right_off), r1 = at(g1, right_off);
    std::vector<Face> faces;
    faces.push_back(vertical_face(scene_, l0, l1, op.height_m, H, nl, wall, SurfaceKind::kWall, left_anchor));
    faces.push_back(vertical_face(scene_, r0, r1, op.height_m, H, -nl, wall, SurfaceKind::kWall, right_anchor));
    faces.push_back(horizontal_face(scene_, r0, l0 - r0, r1 - r0, op.height_m, frame, SurfaceKind::kWall));
    // A lintel starting above 2 m is no obstacle (is_obstacle): no footprint.
    add_faces("lintel", std::move(faces),
              is_obstacle(op.height_m, H) ? std::vector<Vector2d>{l0, l1, r1, r0} : std::vector<Vector2d>{});
  }
  if (o.decorate_left) wall_decorations(a, dir, length, nl, left_off, o);
  if (o.decorate_right) wall_decorations(a, dir, length, -nl, -right_off, o);
}

void SceneBuilder::wall_decorations(const Vector2d& a, const Vector2d& dir, double length,
                                    const Vector2d& face_normal, double face_offset,
                                    const WallOptions& o) {
  // face_offset: distance of the face from the segment a-b along face_normal.
  const Material frame = material(Role::kDoorFrame);
  const Material skirting = material(Role::kSkirting);
  const double off = face_offset + kDecalOffset;
  auto at = [&](double s) -> Vector2d { return a + dir * s + face_normal * off; };
  std::vector<Face> faces;
  std::vector<std::pair<double, double>> busy;  // intervals along the wall without posters
  double cursor = 0.0;
  std::vector<Opening> openings = o.openings;
  std::sort(openings.begin(), openings.end(),
            [](const Opening& x, const Opening& y) { return x.centre_m < y.centre_m; });
  constexpr double kTrim = 0.06, kSkirt = 0.08;
  for (const Opening& op : openings) {
    const double g0 = std::clamp(op.centre_m - op.width_m / 2, 0.0, length);
    const double g1 = std::clamp(op.centre_m + op.width_m / 2, 0.0, length);
    if (g0 > cursor + kTrim) {
      faces.push_back(vertical_face(scene_, at(cursor), at(g0 - kTrim), 0.0, kSkirt, face_normal,
                                    skirting, SurfaceKind::kDecal));
    }
    // Door trim: two jambs and a head. They reach kDecalOffset into the opening so that no slot
    // stays open between the trim (in front of the face) and the jamb's end face.
    const double top = std::min(op.height_m + kTrim, o.height_m);
    const double lip = kDecalOffset;
    if (g0 - kTrim >= 0.0)
      faces.push_back(vertical_face(scene_, at(g0 - kTrim), at(g0 + lip), 0.0, top, face_normal, frame, SurfaceKind::kDecal));
    if (g1 + kTrim <= length)
      faces.push_back(vertical_face(scene_, at(g1 - lip), at(g1 + kTrim), 0.0, top, face_normal, frame, SurfaceKind::kDecal));
    if (op.height_m < o.height_m)
      faces.push_back(vertical_face(scene_, at(g0), at(g1), op.height_m - lip, top, face_normal, frame, SurfaceKind::kDecal));
    busy.emplace_back(g0 - 0.25, g1 + 0.25);
    cursor = g1 + kTrim;
  }
  if (length > cursor + 1e-3) {
    faces.push_back(vertical_face(scene_, at(cursor), at(length), 0.0, kSkirt, face_normal, skirting,
                                  SurfaceKind::kDecal));
  }
  // Posters: regular style, about one per 2 m of free wall.
  if (style_ == SurfaceStyle::kRegular) {
    double s = rng_.uniform(0.2, 1.2);
    while (s < length - 0.5) {
      const double w = rng_.uniform(0.45, 0.9), h = rng_.uniform(0.55, 1.0);
      const double s0 = s, s1 = s + w;
      bool free = s1 < length - 0.15;
      for (const auto& [b0, b1] : busy) free = free && (s1 < b0 || s0 > b1);
      if (free) {
        const double zc = rng_.uniform(1.25, 1.65);
        const Material poster = material(Role::kPoster, poster_count_++ % 16);
        faces.push_back(vertical_face(scene_, at(s0), at(s1), zc - h / 2, zc + h / 2, face_normal,
                                      poster, SurfaceKind::kDecal));
        s = s1 + rng_.uniform(0.4, 1.8);
      } else {
        s += 0.3;
      }
    }
  }
  if (!faces.empty()) add_faces("wall decor", std::move(faces), {});
}

void SceneBuilder::add_room(const AlignedBox2d& box, const RoomOptions& o) {
  const Vector2d lo = box.min(), hi = box.max();
  const double t = o.thickness_m;
  const double ext = o.walls_inward ? 0.0 : t;  // outward walls overlap at the corners
  struct Side {
    RoomDoor::Side side;
    Vector2d a, b;
  };
  const std::array<Side, 4> sides = {{{RoomDoor::Side::kSouth, {lo.x(), lo.y()}, {hi.x(), lo.y()}},
                                      {RoomDoor::Side::kEast, {hi.x(), lo.y()}, {hi.x(), hi.y()}},
                                      {RoomDoor::Side::kNorth, {hi.x(), hi.y()}, {lo.x(), hi.y()}},
                                      {RoomDoor::Side::kWest, {lo.x(), hi.y()}, {lo.x(), lo.y()}}}};
  for (const Side& side : sides) {
    const Vector2d dir = (side.b - side.a).normalized();
    const Vector2d a = side.a - dir * ext, b = side.b + dir * ext;
    WallOptions w;
    w.height_m = o.height_m;
    w.thickness_m = t;
    w.side = o.walls_inward ? WallSide::kLeft : WallSide::kRight;  // CCW: inside is on the left
    w.decorate_left = o.decorate_inside;
    w.decorate_right = o.decorate_outside;
    w.material_variant = o.material_variant;
    for (const RoomDoor& d : o.doors) {
      if (d.side != side.side) continue;
      const bool along_x = side.side == RoomDoor::Side::kSouth || side.side == RoomDoor::Side::kNorth;
      const Vector2d p = along_x ? Vector2d(d.at_m, side.a.y()) : Vector2d(side.a.x(), d.at_m);
      w.openings.push_back({(p - a).dot(dir), d.width_m, d.height_m});
    }
    add_wall(a, b, w);
  }
}

void SceneBuilder::add_corridor(const Vector2d& a, const Vector2d& b, double width_m,
                                const WallOptions& options) {
  const Vector2d dir = (b - a).normalized();
  const Vector2d nl = left_of(dir);
  WallOptions left = options, right = options;
  left.side = WallSide::kLeft;  // thickness away from the corridor
  left.decorate_left = false;
  right.side = WallSide::kRight;
  right.decorate_right = false;
  // The left wall runs a -> b on the corridor's left; its right face is the corridor side.
  left.decorate_right = options.decorate_left || options.decorate_right;
  right.decorate_left = options.decorate_left || options.decorate_right;
  add_wall(a + nl * (width_m / 2), b + nl * (width_m / 2), left);
  add_wall(a - nl * (width_m / 2), b - nl * (width_m / 2), right);
}

ObjectId SceneBuilder::add_box(const Vector2d& centre_xy, const Vector3d& size, double yaw_rad,
                               const Material& sides, const Material& top, double z_bottom_m,
                               const std::string& name) {
  const double z_top = z_bottom_m + size.z();
  auto faces = box_faces(scene_, centre_xy, size, yaw_rad, uniform(sides, top), z_bottom_m,
                         SurfaceKind::kObject, z_bottom_m > 0.01);
  return add_faces(name, std::move(faces),
                   is_obstacle(z_bottom_m, z_top) ? box_footprint(centre_xy, size.head<2>(), yaw_rad)
                                                  : std::vector<Vector2d>{});
}

ObjectId SceneBuilder::add_shelf(const Vector2d& centre_xy, double width_m, double depth_m,
                                 double height_m, double yaw_rad) {
  const int variant = furniture_count_++;
  BoxMaterials m;
  if (style_ == SurfaceStyle::kSparse) {
    const Material plain = material(Role::kShelf, variant % 5);
    m = uniform(plain, plain);
  } else {
    const Material wood = material(Role::kFurniture, variant % 3);
    m = uniform(wood, wood);
    m.front = material(Role::kShelf, variant % 8);
  }
  auto faces = box_faces(scene_, centre_xy, {depth_m, width_m, height_m}, yaw_rad, m, 0.0,
                         SurfaceKind::kObject, false);
  return add_faces("shelf", std::move(faces), box_footprint(centre_xy, {depth_m, width_m}, yaw_rad));
}

ObjectId SceneBuilder::add_table(const Vector2d& centre_xy, const Vector2d& size, double height_m,
                                 double yaw_rad) {
  const Material wood = material(Role::kFurniture, furniture_count_++ % 3);
  constexpr double kSlab = 0.04, kLeg = 0.05;
  auto faces = box_faces(scene_, centre_xy, {size.x(), size.y(), kSlab}, yaw_rad,
                         uniform(wood, wood), height_m - kSlab, SurfaceKind::kObject, true);
  for (int sx : {-1, 1}) {
    for (int sy : {-1, 1}) {
      const Vector2d c = centre_xy + rot(yaw_rad, {sx * (size.x() / 2 - kLeg), sy * (size.y() / 2 - kLeg)});
      auto leg = box_faces(scene_, c, {kLeg, kLeg, height_m - kSlab}, yaw_rad, uniform(wood, wood),
                           0.0, SurfaceKind::kObject, false);
      leg.pop_back();  // the top is hidden under the slab
      faces.insert(faces.end(), leg.begin(), leg.end());
    }
  }
  return add_faces("table", std::move(faces), box_footprint(centre_xy, size, yaw_rad));
}

void SceneBuilder::add_poster(const Vector3d& centre, const Vector2d& normal_xy, double width_m,
                              double height_m) {
  const Vector2d n = normal_xy.normalized();
  const Vector2d along = left_of(n);
  const Vector2d c = centre.head<2>() + n * kDecalOffset;
  const Material poster = material(Role::kPoster, poster_count_++ % 16);
  Face f = vertical_face(scene_, c - along * (width_m / 2), c + along * (width_m / 2),
                         centre.z() - height_m / 2, centre.z() + height_m / 2, n, poster,
                         SurfaceKind::kDecal);
  add_faces("poster", {f}, {});
}

ObjectId SceneBuilder::add_building(const AlignedBox2d& footprint, double height_m) {
  const Material facade = material(Role::kFacade, building_count_++ % 4);
  const Material roof = material(Role::kRoof);
  const Vector2d lo = footprint.min(), hi = footprint.max();
  const double z_anchor = 3.5 * std::ceil(height_m / 3.5);  // whole storeys from the ground
  const std::array<Vector2d, 4> c = {{{lo.x(), lo.y()}, {hi.x(), lo.y()}, {hi.x(), hi.y()}, {lo.x(), hi.y()}}};
  const std::array<Vector2d, 4> out = {{{0, -1}, {1, 0}, {0, 1}, {-1, 0}}};
  std::vector<Face> faces;
  for (int i = 0; i < 4; ++i) {
    const Vector2d a = c[i], b = c[(i + 1) % 4];
    // Anchor at the face's left end as seen from outside, so windows start at the corner.
    const Vector2d right(-out[i].y(), out[i].x());
    const Vector2d left_end = (b - a).dot(right) > 0 ? a : b;
    faces.push_back(vertical_face(scene_, a, b, 0.0, height_m, out[i], facade, SurfaceKind::kWall,
                                  xyz(left_end, z_anchor)));
  }
  faces.push_back(horizontal_face(scene_, lo, Vector2d(hi.x() - lo.x(), 0), Vector2d(0, hi.y() - lo.y()),
                                  height_m, roof, SurfaceKind::kCeiling));
  return add_faces("building", std::move(faces), {c[0], c[1], c[2], c[3]});
}

void SceneBuilder::add_ramp(const Vector2d& start_xy, double heading_rad, const RampOptions& o) {
  const Material surface = material(Role::kCurb);
  const Vector2d dir(std::cos(heading_rad), std::sin(heading_rad));
  const Vector2d nl = left_of(dir);
  const double hw = o.width_m / 2;
  std::vector<Face> ground, sides;
  auto incline = [&](const Vector2d& s, double z0, double z1, double len) {
    // Surface: columns across (left to right), rows along the slope.
    ground.push_back(scene_.quad(xyz(s + nl * hw, z0), xyz(-2 * hw * nl, 0.0),
                                 xyz(dir * len, z1 - z0), surface, SurfaceKind::kGround));
    for (double side : {1.0, -1.0}) {
      const Vector2d e0 = s + nl * (side * hw), e1 = e0 + dir * len;
      const double zt = std::max(z0, z1);
      if (z0 < z1) sides.push_back(scene_.triangle(xyz(e0, 0.0), xyz(e1, 0.0), xyz(e1, zt), surface, SurfaceKind::kObject));
      else sides.push_back(scene_.triangle(xyz(e0, 0.0), xyz(e1, 0.0), xyz(e0, zt), surface, SurfaceKind::kObject));
    }
  };
  incline(start_xy, 0.0, o.rise_m, o.length_m);
  Vector2d s = start_xy + dir * o.length_m;
  if (o.platform_length_m > 0.0) {
    ground.push_back(scene_.quad(xyz(s + nl * hw, o.rise_m), xyz(-2 * hw * nl, 0.0),
                                 xyz(dir * o.platform_length_m, 0.0), surface, SurfaceKind::kGround));
    for (double side : {1.0, -1.0}) {
      const Vector2d e0 = s + nl * (side * hw), e1 = e0 + dir * o.platform_length_m;
      sides.push_back(vertical_face(scene_, e0, e1, 0.0, o.rise_m, nl * side, surface, SurfaceKind::kObject));
    }
    s += dir * o.platform_length_m;
  }
  if (o.descent) {
    incline(s, o.rise_m, 0.0, o.length_m);
    s += dir * o.length_m;
  } else {
    sides.push_back(vertical_face(scene_, s - nl * hw, s + nl * hw, 0.0, o.rise_m, dir, surface, SurfaceKind::kObject));
  }
  add_faces("ramp", std::move(ground), {});
  add_faces("ramp sides", std::move(sides), {});
}

void SceneBuilder::add_ramped_terrace(const Vector2d& start_xy, double heading_rad,
                                      const TerraceOptions& o) {
  const double L = o.ramp_length_m, W = o.ramp_width_m, H = o.rise_m;
  const double TL = o.terrace_length_m, TW = o.terrace_width_m, off = o.terrace_offset_m;
  const double t = o.parapet_thickness_m, ph = o.parapet_height_m;
  if (!(L > 0.0 && W > 0.0 && H > 0.0 && TL > 0.0 && TW > 0.0 && t > 0.0 && ph > 0.0) ||
      !(W > 2.0 * t) || !(TL > 2.0 * t)) {
    throw std::invalid_argument("add_ramped_terrace: sizes must be positive and fit the parapets");
  }
  const double v_left = off + TW / 2, v_right = off - TW / 2;  // terrace edges
  if (W / 2 > v_left - t + 1e-9 || -W / 2 < v_right + (o.right_edge_abuts ? 0.0 : t) - 1e-9) {
    throw std::invalid_argument("add_ramped_terrace: the ramp is wider than the terrace's edge");
  }
  const Vector2d dir(std::cos(heading_rad), std::sin(heading_rad));
  const Vector2d nl = left_of(dir);
  auto at = [&](double u, double v) -> Vector2d { return start_xy + dir * u + nl * v; };
  auto at3 = [&](double u, double v, double z) -> Vector3d { return xyz(at(u, v), z); };
  auto deck_z = [&](double u) { return std::clamp(u / L, 0.0, 1.0) * H; };

  const Material deck = material(Role::kRampDeck);
  const Material top = material(Role::kPavers);
  const Material side = material(Role::kRetainingWall);
  const Material parapet = material(Role::kParapet);

  // Drivable surfaces: the deck and the terrace top in three strips (beside the ramp on the
  // right, in line with it, beside it on the left), so that every shared edge has the same end
  // points on both faces. Columns across (left to right), rows along the heading; the strips
  // share one texture anchor so the slabs continue across them.
  std::vector<Face> ground;
  ground.push_back(scene_.quad(at3(0, W / 2, 0.0), at3(0, -W / 2, 0.0) - at3(0, W / 2, 0.0),
                               at3(L, W / 2, H) - at3(0, W / 2, 0.0), deck, SurfaceKind::kGround));
  const Vector3d top_anchor = at3(L, v_left, H);
  const std::array<std::pair<double, double>, 3> strips = {
      {{W / 2, v_left}, {-W / 2, W / 2}, {v_right, -W / 2}}};
  for (const auto& [v0, v1] : strips) {  // v0 < v1
    if (!(v1 - v0 > 1e-9)) continue;
    ground.push_back(scene_.quad(at3(L, v1, H), xyz(nl * (v0 - v1), 0.0), xyz(dir * TL, 0.0), top,
                                 SurfaceKind::kGround, top_anchor));
  }
  add_faces("terrace ramp deck", std::move(ground), {});

  // The structure's sides, from the ground up to the deck / terrace top.
  std::vector<Face> sides;
  for (double sv : {1.0, -1.0}) {
    // The triangle under the deck's edge, textured as the vertical rectangle it is cut from (so
    // brick courses stay horizontal and to scale).
    const double v = sv * W / 2;
    Face f = vertical_face(scene_, at(0, v), at(L, v), 0.0, H, nl * sv, side, SurfaceKind::kWall);
    f.vertices = {at3(0, v, 0.0), at3(L, v, 0.0), at3(L, v, H), at3(L, v, H)};
    f.vertex_count = 3;
    sides.push_back(f);
  }
  const double u_far = L + TL;
  sides.push_back(vertical_face(scene_, at(u_far, v_right), at(u_far, v_left), 0.0, H, dir, side,
                                SurfaceKind::kWall));
  sides.push_back(vertical_face(scene_, at(L, v_left), at(u_far, v_left), 0.0, H, nl, side,
                                SurfaceKind::kWall));
  if (!o.right_edge_abuts) {
    sides.push_back(vertical_face(scene_, at(L, v_right), at(u_far, v_right), 0.0, H, -nl, side,
                                  SurfaceKind::kWall));
  }
  if (v_left - W / 2 > 1e-9) {
    sides.push_back(vertical_face(scene_, at(L, W / 2), at(L, v_left), 0.0, H, -dir, side,
                                  SurfaceKind::kWall));
  }
  if (-W / 2 - v_right > 1e-9) {
    sides.push_back(vertical_face(scene_, at(L, v_right), at(L, -W / 2), 0.0, H, -dir, side,
                                  SurfaceKind::kWall));
  }
  add_faces("terrace ramp sides", std::move(sides), {});

  // Parapets: boxes over [u0, u1] x [v0, v1] standing on the deck (their bottom and top rise
  // with it). Faces flagged false in `draw` (at u0, u1, v0, v1) are left out: they lie inside a
  // neighbouring parapet or against the abutting wall (where they would fight with its face).
  struct Draw {
    bool u0 = true, u1 = true, v0 = true, v1 = true;
  };
  auto parapet_box = [&](double u0, double u1, double v0, double v1, Draw draw) {
    const double z0 = deck_z(u0), z1 = deck_z(u1);
    std::vector<Face> faces;
    for (const bool left_face : {false, true}) {
      if (!(left_face ? draw.v1 : draw.v0)) continue;
      // Columns to the right of a viewer facing the face from outside.
      const double v = left_face ? v1 : v0;
      const double ua = left_face ? u1 : u0, ub = left_face ? u0 : u1;
      const double za = left_face ? z1 : z0, zb = left_face ? z0 : z1;
      faces.push_back(scene_.quad(at3(ua, v, za + ph), at3(ub, v, zb) - at3(ua, v, za),
                                  Vector3d(0, 0, -ph), parapet, SurfaceKind::kObject));
    }
    faces.push_back(scene_.quad(at3(u0, v1, z0 + ph), at3(u1, v1, z1 + ph) - at3(u0, v1, z0 + ph),
                                xyz(nl * (v0 - v1), 0.0), parapet, SurfaceKind::kObject));
    if (draw.u0) {
      faces.push_back(vertical_face(scene_, at(u0, v0), at(u0, v1), z0, z0 + ph, -dir, parapet,
                                    SurfaceKind::kObject));
    }
    if (draw.u1) {
      faces.push_back(vertical_face(scene_, at(u1, v0), at(u1, v1), z1, z1 + ph, dir, parapet,
                                    SurfaceKind::kObject));
    }
    add_faces("parapet", std::move(faces), {at(u0, v0), at(u1, v0), at(u1, v1), at(u0, v1)});
  };
  const bool abuts = o.right_edge_abuts;
  // Along the ramp; their top ends meet the terrace's near pieces.
  parapet_box(0.0, L, W / 2 - t, W / 2, {.u1 = false});
  parapet_box(0.0, L, -W / 2, -W / 2 + t, {.u1 = false});
  // The terrace's far edge, full width; its left and right edges up to it.
  parapet_box(u_far - t, u_far, v_right, v_left, {.v0 = !abuts});
  parapet_box(L, u_far - t, v_left - t, v_left, {.u1 = false});
  if (!abuts) parapet_box(L, u_far - t, v_right, v_right + t, {.u1 = false});
  // The near edge beside the ramp's mouth, from the ramp's parapets to the side parapets.
  const double v_right_inner = abuts ? v_right : v_right + t;
  if (v_left - t - W / 2 > 1e-9) parapet_box(L, L + t, W / 2 - t, v_left - t, {.v1 = false});
  if (-W / 2 - v_right_inner > 1e-9) {
    parapet_box(L, L + t, v_right_inner, -W / 2 + t, {.v0 = false});
  }
}

void SceneBuilder::add_road(const Vector2d& a, const Vector2d& b, const RoadOptions& o) {
  const double length = (b - a).norm();
  if (!(length > 1e-6)) return;
  const Vector2d dir = (b - a) / length;
  const Vector2d nl = left_of(dir);
  const double hw = o.width_m / 2;
  const Material road = material(o.snowy ? Role::kSnow : Role::kAsphalt);
  Material curb = material(Role::kCurb);
  if (o.snowy) curb = material(Role::kSnow, 1);
  const Material walk = material(o.snowy ? Role::kSnow : Role::kPavement, o.snowy ? 2 : 0);
  constexpr double kRoadZ = 0.002, kMarkZ = 0.004;
  // Asphalt (rows across, columns along the road).
  add_faces("road",
            {scene_.quad(xyz(a + nl * hw, kRoadZ), xyz(b - a, 0.0), xyz(-2 * hw * nl, 0.0), road,
                         SurfaceKind::kGround, Vector3d(0, 0, kRoadZ))},
            {});
  for (double side : {1.0, -1.0}) {
    const double c_off = side * (hw + o.curb_width_m / 2);
    const Vector2d centre = (a + b) / 2 + nl * c_off;
    const double yaw = std::atan2(dir.y(), dir.x());
    add_box(centre, {length, o.curb_width_m, o.curb_height_m}, yaw, curb, curb, 0.0, "curb");
    if (o.sidewalk_width_m > 0.0) {
      const double w0 = hw + o.curb_width_m, w1 = w0 + o.sidewalk_width_m;
      const Vector2d p0 = a + nl * (side * w0), p1 = a + nl * (side * w1);
      add_faces("sidewalk",
                {scene_.quad(xyz(p0, o.curb_height_m), xyz(b - a, 0.0), xyz(p1 - p0, 0.0), walk,
                             SurfaceKind::kGround, Vector3d(0, 0, o.curb_height_m))},
                {});
      // Outer edge of the raised sidewalk.
      add_faces("sidewalk edge",
                {vertical_face(scene_, p1, p1 + (b - a), 0.0, o.curb_height_m, nl * side, curb,
                               SurfaceKind::kObject)},
                {});
    }
  }
  if (o.markings && !o.snowy) {
    const Material paint = material(Role::kLaneMarking);
    std::vector<Face> marks;
    constexpr double kDash = 3.0, kGap = 6.0, kCentreW = 0.12, kEdgeW = 0.15;
    for (double s = 0.0; s + kDash <= length; s += kDash + kGap) {
      const Vector2d p = a + dir * s - nl * (kCentreW / 2);
      marks.push_back(scene_.quad(xyz(p, kMarkZ), xyz(dir * kDash, 0.0), xyz(nl * kCentreW, 0.0),
                                  paint, SurfaceKind::kDecal));
    }
    for (double side : {1.0, -1.0}) {
      const Vector2d p = a + nl * (side * (hw - 0.3) - kEdgeW / 2);
      marks.push_back(scene_.quad(xyz(p, kMarkZ), xyz(b - a, 0.0), xyz(nl * kEdgeW, 0.0), paint,
                                  SurfaceKind::kDecal));
    }
    add_faces("lane markings", std::move(marks), {});
  }
}

ObjectId SceneBuilder::add_lamp_post(const Vector2d& xy, double height_m) {
  const Material metal = material(Role::kMetal);
  const Material lamp = material(Role::kCeilingLamp);
  auto faces = box_faces(scene_, xy, {0.15, 0.15, height_m}, 0.0, uniform(metal, metal), 0.0,
                         SurfaceKind::kObject, false);
  auto arm = box_faces(scene_, xy + Vector2d(0.5, 0), {1.0, 0.1, 0.1}, 0.0, uniform(metal, metal),
                       height_m - 0.1, SurfaceKind::kObject, true);
  auto head = box_faces(scene_, xy + Vector2d(0.9, 0), {0.4, 0.25, 0.12}, 0.0, uniform(metal, metal),
                        height_m - 0.22, SurfaceKind::kObject, false);
  faces.insert(faces.end(), arm.begin(), arm.end());
  faces.insert(faces.end(), head.begin(), head.end());
  faces.push_back(horizontal_face(scene_, xy + Vector2d(0.72, -0.1), Vector2d(0.36, 0), Vector2d(0, 0.2),
                                  height_m - 0.225, lamp, SurfaceKind::kDecal));
  return add_faces("lamp post", std::move(faces), box_footprint(xy, {0.15, 0.15}, 0.0));
}

ObjectId SceneBuilder::add_tree(const Vector2d& xy) {
  const Material trunk = material(Role::kTrunk);
  const Material leaves = material(Role::kFoliage);
  const double yaw = rng_.uniform(0.0, 1.57);
  const double h = rng_.uniform(2.0, 2.8), crown = rng_.uniform(2.2, 3.4);
  auto faces = box_faces(scene_, xy, {0.3, 0.3, h}, yaw, uniform(trunk, trunk), 0.0,
                         SurfaceKind::kObject, false);
  for (double dyaw : {0.0, 0.785}) {
    auto c = box_faces(scene_, xy, {crown, crown * 0.8, crown * 0.9}, yaw + dyaw,
                       uniform(leaves, leaves), h - 0.3, SurfaceKind::kObject, true);
    faces.insert(faces.end(), c.begin(), c.end());
  }
  return add_faces("tree", std::move(faces), box_footprint(xy, {0.3, 0.3}, yaw));
}

ObjectId SceneBuilder::add_bench(const Vector2d& xy, double yaw_rad) {
  const Material wood = material(Role::kFurniture, 7);
  const Material metal = material(Role::kMetal);
  auto faces = box_faces(scene_, xy, {1.6, 0.45, 0.05}, yaw_rad, uniform(wood, wood), 0.42,
                         SurfaceKind::kObject, true);
  auto back = box_faces(scene_, xy + rot(yaw_rad, {0, 0.2}), {1.6, 0.05, 0.4}, yaw_rad,
                        uniform(wood, wood), 0.5, SurfaceKind::kObject, true);
  faces.insert(faces.end(), back.begin(), back.end());
  for (double sx : {-0.7, 0.7}) {
    auto leg = box_faces(scene_, xy + rot(yaw_rad, {sx, 0}), {0.06, 0.45, 0.42}, yaw_rad,
                         uniform(metal, metal), 0.0, SurfaceKind::kObject, false);
    faces.insert(faces.end(), leg.begin(), leg.end());
  }
  return add_faces("bench", std::move(faces), box_footprint(xy, {1.6, 0.45}, yaw_rad));
}

Object SceneBuilder::person_object() {
  const int v = person_count_++;
  auto tex = [&](TextureKind kind) {
    TextureSpec spec;
    spec.kind = kind;
    spec.seed = hash_combine(hash_combine(seed_, 0x9E750), static_cast<std::uint64_t>(v));
    Material m;
    m.texture = scene_.add_texture(make_texture(spec));
    m.metres_per_texel = 0.0;
    return m;
  };
  const Material legs = tex(TextureKind::kTrousers), torso = tex(TextureKind::kShirt);
  const Material head = tex(TextureKind::kHead);
  Object o;
  o.name = "person";
  o.faces = box_faces(scene_, {0, 0}, {0.25, 0.4, 0.85}, 0.0, uniform(legs, legs), 0.0,
                      SurfaceKind::kObject, false);
  auto t = box_faces(scene_, {0, 0}, {0.3, 0.5, 0.65}, 0.0, uniform(torso, torso), 0.85,
                     SurfaceKind::kObject, true);
  auto h = box_faces(scene_, {0, 0}, {0.2, 0.2, 0.22}, 0.0, uniform(head, head), 1.5,
                     SurfaceKind::kObject, true);
  o.faces.insert(o.faces.end(), t.begin(), t.end());
  o.faces.insert(o.faces.end(), h.begin(), h.end());
  o.footprint = box_footprint({0, 0}, {0.3, 0.5}, 0.0);
  return o;
}

Object SceneBuilder::car_object() {
  const int v = car_count_++;
  static constexpr std::array<Rgb, 6> kPaint = {
      {{200, 20, 30}, {20, 40, 110}, {225, 225, 225}, {30, 30, 35}, {150, 155, 160}, {20, 100, 60}}};
  Rng r(hash_combine(hash_combine(seed_, 0xCA5), static_cast<std::uint64_t>(v)));
  const Rgb paint = kPaint[static_cast<std::size_t>(r.uniform_int(0, 5))];
  auto tex = [&](TextureKind kind) {
    TextureSpec spec;
    spec.kind = kind;
    spec.seed = r.next();
    spec.color = paint;
    spec.use_color = true;
    Material m;
    m.texture = scene_.add_texture(make_texture(spec));
    m.metres_per_texel = kind == TextureKind::kSolid ? 0.05 : 0.0;
    return m;
  };
  const Material body = tex(TextureKind::kCarBody), front = tex(TextureKind::kCarFront);
  const Material window = tex(TextureKind::kCarWindow), roof = tex(TextureKind::kSolid);
  Object o;
  o.name = "car";
  BoxMaterials bm{front, body, front, body, roof, roof};
  o.faces = box_faces(scene_, {0, 0}, {4.2, 1.8, 0.95}, 0.0, bm, 0.0, SurfaceKind::kObject, false);
  auto cabin = box_faces(scene_, {-0.3, 0}, {2.3, 1.6, 0.55}, 0.0, uniform(window, roof), 0.95,
                         SurfaceKind::kObject, false);
  o.faces.insert(o.faces.end(), cabin.begin(), cabin.end());
  o.footprint = box_footprint({0, 0}, {4.2, 1.8}, 0.0);
  return o;
}

ObjectId SceneBuilder::add_person(const Motion& motion) {
  return scene_.add_dynamic(person_object(), motion);
}

ObjectId SceneBuilder::add_car(const Motion& motion) {
  return scene_.add_dynamic(car_object(), motion);
}

ObjectId SceneBuilder::add_parked_car(const Vector2d& xy, double yaw_rad) {
  Object o = car_object();
  const slam::geometry::SE3 T(slam::geometry::SO3::exp(Vector3d(0, 0, yaw_rad)), xyz(xy, 0.0));
  for (Face& f : o.faces) f = f.transformed(T);
  for (Vector2d& p : o.footprint) p = (T * xyz(p, 0.0)).head<2>();
  return scene_.add_static(std::move(o));
}

ObjectId SceneBuilder::add_box_obstacle(const Motion& motion, const Vector3d& size) {
  const Material card = material(Role::kCardboard, box_count_++ % 4);
  Object o;
  o.name = "box obstacle";
  o.faces = box_faces(scene_, {0, 0}, size, 0.0, uniform(card, card), 0.0, SurfaceKind::kObject, false);
  o.footprint = box_footprint({0, 0}, size.head<2>(), 0.0);
  return scene_.add_dynamic(std::move(o), motion);
}

namespace {
template <typename F>
ObjectId with_builder(Scene& scene, std::uint64_t seed, F&& f) {
  SceneBuilder b(std::move(scene), SurfaceStyle::kOutdoor, seed);
  const ObjectId id = f(b);
  scene = b.take();
  return id;
}
}  // namespace

ObjectId add_person(Scene& scene, const Motion& motion, std::uint64_t seed) {
  return with_builder(scene, seed, [&](SceneBuilder& b) { return b.add_person(motion); });
}
ObjectId add_car(Scene& scene, const Motion& motion, std::uint64_t seed) {
  return with_builder(scene, seed, [&](SceneBuilder& b) { return b.add_car(motion); });
}
ObjectId add_box_obstacle(Scene& scene, const Motion& motion, const Vector3d& size,
                          std::uint64_t seed) {
  return with_builder(scene, seed, [&](SceneBuilder& b) { return b.add_box_obstacle(motion, size); });
}

}  // namespace sim::render
