// The ready-made layouts. The numbers here are the ones documented in scene_builder.hpp; the
// tests (tests/sim/render/worlds_test.cpp) check the documented free driving regions.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "sim/render/scene_builder.hpp"

namespace sim::render {

using Eigen::AlignedBox2d;
using Eigen::Vector2d;
using Eigen::Vector3d;

namespace {

constexpr double kPi = 3.14159265358979323846;

AlignedBox2d box(double x0, double y0, double x1, double y1) {
  return AlignedBox2d(Vector2d(x0, y0), Vector2d(x1, y1));
}

Lighting outdoor_lighting(bool overcast) {
  Lighting l;
  l.to_light_world = Vector3d(0.45, -0.35, 0.8).normalized();
  l.ambient = overcast ? 0.72f : 0.52f;
  l.diffuse = overcast ? 0.22f : 0.50f;
  l.headlight = 0.04f;
  l.headlight_range_m = 10.0f;
  l.sky_zenith = overcast ? Rgb{200, 205, 212} : Rgb{95, 140, 210};
  l.sky_horizon = overcast ? Rgb{225, 228, 232} : Rgb{200, 215, 232};
  return l;
}

// Furniture along one inner wall face: the strip of depth <= 0.6 m in front of the wall from
// s = 0 to `length` (a + dir * s), facing `inward`. `keep_out` are intervals of s to leave free.
void furnish_wall(SceneBuilder& b, const Vector2d& a, const Vector2d& dir, double length,
                  const Vector2d& inward, std::vector<std::pair<double, double>> keep_out,
                  double density) {
  Rng& rng = b.rng();
  const bool sparse = b.style() == SurfaceStyle::kSparse;
  const double yaw_in = std::atan2(inward.y(), inward.x());
  double s = rng.uniform(0.15, 0.8);
  while (s < length - 0.3) {
    if (!rng.chance(density)) {
      s += rng.uniform(0.4, 1.2);
      continue;
    }
    const int kind = sparse ? 1 : rng.uniform_int(0, 9);
    double w, d;
    if (kind <= 3) { w = rng.uniform(0.8, 1.4); d = 0.35; }        // bookshelf
    else if (kind <= 5) { w = rng.uniform(0.6, 1.0); d = 0.45; }   // cabinet
    else if (kind <= 7) { w = rng.uniform(0.4, 0.55); d = w; }     // cardboard boxes
    else { w = 0.4; d = 0.4; }                                     // plant
    if (sparse) { w = rng.uniform(0.7, 1.2); d = 0.45; }
    const double s0 = s, s1 = s + w;
    bool ok = s1 < length - 0.1;
    for (const auto& [k0, k1] : keep_out) ok = ok && (s1 < k0 || s0 > k1);
    if (!ok) {
      s += 0.25;
      continue;
    }
    const Vector2d c = a + dir * ((s0 + s1) / 2) + inward * (d / 2 + 0.02);
    if (kind <= 3 && !sparse) {
      b.add_shelf(c, w, d, rng.uniform(1.5, 2.0), yaw_in);
    } else if (kind <= 5 || sparse) {
      const Material m = b.material(Role::kFurniture, rng.uniform_int(0, 4));
      b.add_box(c, {d, w, rng.uniform(0.75, 1.0)}, yaw_in, m, m, 0.0, "cabinet");
    } else if (kind <= 7) {
      const Material card = b.material(Role::kCardboard, rng.uniform_int(0, 3));
      const double h = w * rng.uniform(0.8, 1.0);
      b.add_box(c, {d, w, h}, yaw_in + rng.uniform(-0.1, 0.1), card, card, 0.0, "boxes");
      if (rng.chance(0.5)) {
        const double w2 = w * 0.8;
        b.add_box(c, {w2, w2, w2 * 0.9}, yaw_in + rng.uniform(-0.3, 0.3), card, card, h, "boxes");
      }
    } else {
      const Material pot = b.material(Role::kFurniture, 4);
      const Material leaves = b.material(Role::kFoliage);
      b.add_box(c, {0.35, 0.35, 0.4}, yaw_in, pot, pot, 0.0, "plant pot");
      b.add_box(c, {0.4, 0.4, 0.6}, yaw_in + 0.4, leaves, leaves, 0.4, "plant");
    }
    s = s1 + rng.uniform(0.1, 0.9);
  }
}

}  // namespace

World make_indoor_world(SurfaceStyle style, std::uint64_t seed) {
  if (style == SurfaceStyle::kOutdoor) style = SurfaceStyle::kRegular;
  SceneBuilder b(style, seed);
  constexpr double kH = 2.6;
  b.add_ground(box(-5.5, -4.5, 5.5, 4.5), Role::kFloor);
  b.add_ceiling(box(-5.0, -4.0, 5.0, 4.0), kH);

  // Outer room: inner faces at x = +-5, y = +-4.
  RoomOptions outer;
  outer.height_m = kH;
  outer.thickness_m = 0.15;
  outer.decorate_inside = true;
  b.add_room(box(-5.0, -4.0, 5.0, 4.0), outer);

  // Central block: outer faces at x = +-2.5, y = +-1.5, doors at x = 0 north and south.
  RoomOptions block;
  block.height_m = kH;
  block.walls_inward = true;
  block.decorate_inside = true;
  block.decorate_outside = true;
  block.material_variant = 1;
  block.doors = {{RoomDoor::Side::kSouth, 0.0, 0.9, 2.05}, {RoomDoor::Side::kNorth, 0.0, 0.9, 2.05}};
  b.add_room(box(-2.5, -1.5, 2.5, 1.5), block);

  // Partitions with 1.6 m doorways on the loop.
  for (double sx : {-1.0, 1.0}) {
    for (double sy : {-1.0, 1.0}) {
      WallOptions w;
      w.height_m = kH;
      w.thickness_m = 0.12;
      w.material_variant = 2;
      w.openings = {{1.0, 1.6, 2.1}};
      b.add_wall({sx * 2.5, sy * 1.5}, {sx * 2.5, sy * 4.0}, w);
    }
  }

  // Closed doors (decals) on the outer walls, with trims.
  const Material door = b.material(Role::kDoor);
  const Material frame = b.material(Role::kDoorFrame);
  struct DoorDecal {
    Vector2d centre, inward;
  };
  const std::array<DoorDecal, 4> doors = {{{{0.0, -4.0}, {0, 1}}, {{0.0, 4.0}, {0, -1}},
                                           {{-5.0, 0.0}, {1, 0}}, {{5.0, -1.0}, {-1, 0}}}};
  for (const DoorDecal& d : doors) {
    // Seen from inside (looking along -inward) the viewer's right is `right`.
    const Vector3d right(-d.inward.y(), d.inward.x(), 0.0);
    auto at = [&](double offset) {
      const Vector2d p = d.centre + d.inward * offset;
      return Vector3d(p.x(), p.y(), 0.0);
    };
    Object o;
    o.name = "door";
    o.faces.push_back(b.scene().quad(at(0.006) - right * 0.45 + Vector3d(0, 0, 2.05), right * 0.9,
                                     Vector3d(0, 0, -2.05), door, SurfaceKind::kDecal));
    for (double side : {-1.0, 1.0}) {
      o.faces.push_back(b.scene().quad(at(0.005) + right * (side * 0.48 - 0.03) + Vector3d(0, 0, 2.11),
                                       right * 0.06, Vector3d(0, 0, -2.11), frame, SurfaceKind::kDecal));
    }
    o.faces.push_back(b.scene().quad(at(0.005) - right * 0.51 + Vector3d(0, 0, 2.11), right * 1.02,
                                     Vector3d(0, 0, -0.06), frame, SurfaceKind::kDecal));
    b.scene().add_static(std::move(o));
  }

  // Furniture strips along the outer walls (<= 0.6 m deep), clear of partitions and doors.
  const double density = style == SurfaceStyle::kSparse ? 0.12 : 0.8;
  // South wall, from west to east, s = x + 5.
  furnish_wall(b, {-5, -4}, {1, 0}, 10.0, {0, 1}, {{2.3, 2.7}, {4.4, 5.6}, {7.3, 7.7}}, density);
  // North wall, from east to west, s = 5 - x.
  furnish_wall(b, {5, 4}, {-1, 0}, 10.0, {0, -1}, {{2.3, 2.7}, {4.4, 5.6}, {7.3, 7.7}}, density);
  // East wall, south to north, s = y + 4; door at y = -1.
  furnish_wall(b, {5, -4}, {0, 1}, 8.0, {-1, 0}, {{0.0, 0.62}, {2.4, 3.6}, {7.38, 8.0}}, density);
  // West wall, north to south, s = 4 - y; door at y = 0.
  furnish_wall(b, {-5, 4}, {0, -1}, 8.0, {1, 0}, {{0.0, 0.62}, {3.4, 4.6}, {7.38, 8.0}}, density);

  // Inside the central block.
  b.add_table({-1.2, 0.1}, {1.2, 0.8}, 0.75, 0.0);
  b.add_shelf({2.15, 0.0}, 1.6, 0.35, 1.8, kPi);
  const Material card = b.material(Role::kCardboard, 1);
  b.add_box({-2.0, -1.0}, {0.5, 0.5, 0.45}, 0.3, card, card, 0.0, "boxes");
  if (style == SurfaceStyle::kRegular) {
    b.add_table({1.0, 0.9}, {0.8, 0.6}, 0.72, 0.2);
    b.add_shelf({-2.15, 0.6}, 0.9, 0.35, 1.6, 0.0);
  }

  World w;
  w.scene = b.take();
  w.description = std::string("indoor 10 x 8 m, ") +
                  (style == SurfaceStyle::kSparse ? "sparse" : "regular") +
                  " style: rooms and halls around a central block, loop through four doorways";
  w.free_path = {{-3.5, -2.5}, {3.5, -2.5}, {3.5, 2.5}, {-3.5, 2.5}};
  w.free_path_closed = true;
  w.free_half_width_m = 0.75;
  w.start_xy = {0.0, -2.5};
  w.start_yaw_rad = 0.0;
  return w;
}

World make_alias_world(SurfaceStyle style, std::uint64_t seed, const AliasWorldOptions& options) {
  if (style == SurfaceStyle::kOutdoor) style = SurfaceStyle::kRegular;
  if (options.rooms < 2) throw std::invalid_argument("make_alias_world: need at least 2 rooms");
  constexpr double kH = 2.6, kT = 0.12, kPitch = AliasWorldOptions::kRoomPitchM;
  constexpr double kHalf = kPitch / 2 - kT;  // inner half size (1.68 m)
  const int n = options.rooms;
  const double length = n * kPitch;
  SceneBuilder b(style, seed);
  // The floor beyond the first and the last room (the vestibules); each room has its own floor,
  // copied with the room below, so that every room's floor is the same picture (the floor
  // texture itself repeats only every 9.6 m).
  constexpr double kFloorY = kPitch / 2 + 0.5;
  b.add_ground(box(-1.0, -kFloorY, 0.0, kFloorY), Role::kFloor);
  b.add_ground(box(length, -kFloorY, length + 1.0, kFloorY), Role::kFloor);
  // The end vestibules beyond the outer doorways, closed: 0.6 m deep, with a closed door decal.
  b.add_ceiling(box(-0.6, -0.9, 0.0, 0.9), kH);
  b.add_ceiling(box(length, -0.9, length + 0.6, 0.9), kH);
  WallOptions vestibule;
  vestibule.height_m = kH;
  vestibule.thickness_m = kT;
  vestibule.material_variant = 2;
  for (double side : {-1.0, 1.0}) {  // west (-1) and east (+1) end: inner faces 0.6 m out, |y| = 0.9
    const double x0 = side < 0 ? 0.0 : length, x1 = x0 + side * (0.6 + kT / 2);
    b.add_wall({x1, -0.9 - kT}, {x1, 0.9 + kT}, vestibule);
    for (double y : {-0.9 - kT / 2, 0.9 + kT / 2}) b.add_wall({x0, y}, {x1 + side * kT / 2, y}, vestibule);
  }

  // Room 0, built once: inner faces at x in [0.12, 3.48], |y| <= 1.68; walls 0.12 m outward
  // (neighbouring rooms' walls meet at x = k * 3.6: a 0.24 m wall between rooms); doorways
  // 1.2 m wide, 2.05 m high, centred on y = 0 in the west and east walls.
  const std::size_t first = b.scene().object_count();
  b.add_ground(box(0.0, -kFloorY, kPitch, kFloorY), Role::kFloor);
  b.add_ceiling(box(kT, -kHalf, kPitch - kT, kHalf), kH);
  RoomOptions room;
  room.height_m = kH;
  room.thickness_m = kT;
  room.decorate_inside = true;
  room.doors = {{RoomDoor::Side::kWest, 0.0, 1.2, 2.05}, {RoomDoor::Side::kEast, 0.0, 1.2, 2.05}};
  b.add_room(box(kT, -kHalf, kPitch - kT, kHalf), room);
  // Furniture in the 0.6 m strips along the walls, clear of the doorways and of the corners'
  // neighbours (s: distance along the wall from its start).
  const double density = style == SurfaceStyle::kSparse ? 0.3 : 0.85;
  const double w = kPitch - 2 * kT;  // 3.36 m
  furnish_wall(b, {kT, -kHalf}, {1, 0}, w, {0, 1}, {}, density);               // south, west to east
  furnish_wall(b, {kPitch - kT, kHalf}, {-1, 0}, w, {0, -1}, {}, density);     // north, east to west
  furnish_wall(b, {kPitch - kT, -kHalf}, {0, 1}, w, {-1, 0},
               {{0.0, 0.62}, {w / 2 - 0.8, w / 2 + 0.8}, {w - 0.62, w}}, density);  // east, S to N
  furnish_wall(b, {kT, kHalf}, {0, -1}, w, {1, 0},
               {{0.0, 0.62}, {w / 2 - 0.8, w / 2 + 0.8}, {w - 0.62, w}}, density);  // west, N to S
  const std::size_t last = b.scene().object_count();
  // Rooms 1..n-1: exact copies of room 0, moved along x (same faces, textures and texture
  // mapping, so a camera at the same pose relative to any room sees the same picture of it).
  for (int k = 1; k < n; ++k) {
    const Vector3d shift(k * kPitch, 0.0, 0.0);
    const slam::geometry::SE3 T(Eigen::Quaterniond::Identity(), shift);
    for (std::size_t id = first; id < last; ++id) {
      Object o = b.scene().object(static_cast<ObjectId>(id));
      for (Face& f : o.faces) f = f.transformed(T);
      for (Vector2d& p : o.footprint) p += shift.head<2>();
      b.scene().add_static(std::move(o));
    }
  }

  World out;
  out.scene = b.take();
  out.description = std::to_string(n) + " identical rooms (" +
                    (style == SurfaceStyle::kSparse ? "sparse" : "regular") +
                    " style) in a row, 3.6 m apart, joined by doorways on y = 0";
  out.free_path = {{0.9, 0.0}, {length - 0.9, 0.0}};
  out.free_path_closed = false;
  out.free_half_width_m = 0.45;
  out.start_xy = {0.9, 0.0};
  out.start_yaw_rad = 0.0;
  return out;
}

World make_outdoor_world(std::uint64_t seed) {
  SceneBuilder b(SurfaceStyle::kOutdoor, seed);
  b.scene().lighting() = outdoor_lighting(false);
  b.add_ground(box(-120, -80, 120, 100), Role::kPavement);
  // Lawn north of the loop (above the pavement by 1 mm).
  b.add_ground(box(-30, 36, 30, 42), Role::kGrass, 0.001);

  b.add_building(box(-20, 8, 20, 28), 12.0);
  b.add_building(box(-45, -40, -12, -12), 9.0);
  b.add_building(box(-8, -34, 16, -12), 15.0);
  b.add_building(box(20, -38, 60, -12), 7.0);
  b.add_building(box(-70, 6, -34, 40), 10.0);
  b.add_building(box(-30, 44, 30, 60), 18.0);
  b.add_building(box(46, 10, 66, 30), 12.0);

  RoadOptions road;
  road.sidewalk_width_m = 0.0;  // the plaza pavement meets the curb
  b.add_road({-120, -3.5}, {120, -3.5}, road);
  for (double x : {-40.0, -25.0, 10.0, 35.0}) b.add_parked_car({x, -5.5}, 0.0);

  for (double x = -36.0; x <= 36.0; x += 12.0) b.add_lamp_post({x, 1.0});
  for (double x : {-14.0, -6.0, 6.0, 14.0}) b.add_bench({x, 7.0}, kPi);
  for (double x : {-20.0, -8.0, 4.0, 16.0}) b.add_tree({x, 38.0});
  for (double y : {10.0, 18.0, 26.0}) b.add_tree({-30.0, y});

  b.add_ramp({30.0, 4.0}, 0.0, RampOptions{});

  // The 3 m ramp (x = 28..58 on y = 34) up to the terrace [58, 66] x [30, 38] against the east
  // building's north face, and that building's entrance on the terrace: a double door (decal).
  TerraceOptions terrace;  // 30 m at 10 %, 3.6 m wide, 8 x 8 m terrace at 3 m, 0.7 m parapets
  terrace.right_edge_abuts = true;
  b.add_ramped_terrace({28.0, 34.0}, 0.0, terrace);
  {
    const Material door = b.material(Role::kDoor);
    const Material frame = b.material(Role::kDoorFrame);
    constexpr double kFace = 30.0, kBottom = 3.0, kDoorH = 2.2, kLeaf = 0.95, kTrim = 0.08;
    // Seen from the terrace (looking along -y) the viewer's right is -x: columns run along -x.
    auto decal = [&](double x_left, double x_right, double z_top, double z_bottom, double dy,
                     const Material& m) {
      return b.scene().quad(Vector3d(x_right, kFace + dy, z_top), Vector3d(x_left - x_right, 0, 0),
                            Vector3d(0, 0, z_bottom - z_top), m, SurfaceKind::kDecal);
    };
    Object o;
    o.name = "entrance";
    o.faces.push_back(decal(62.0 - kLeaf, 62.0, kBottom + kDoorH, kBottom, 0.006, door));
    o.faces.push_back(decal(62.0, 62.0 + kLeaf, kBottom + kDoorH, kBottom, 0.006, door));
    const double x0 = 62.0 - kLeaf - kTrim, x1 = 62.0 + kLeaf + kTrim;
    const double top = kBottom + kDoorH + kTrim;
    o.faces.push_back(decal(x0, x0 + kTrim, top, kBottom, 0.005, frame));
    o.faces.push_back(decal(x1 - kTrim, x1, top, kBottom, 0.005, frame));
    o.faces.push_back(decal(x0, x1, top, kBottom + kDoorH, 0.005, frame));
    b.scene().add_static(std::move(o));
  }

  World w;
  w.scene = b.take();
  w.description =
      "outdoor: 40 x 20 m building in a block, road with curbs, ramp east of the loop, 3 m ramp "
      "up to a terrace at a building entrance";
  w.free_path = {{-24, 4}, {24, 4}, {24, 32}, {-24, 32}};
  w.free_path_closed = true;
  w.free_half_width_m = 2.0;
  w.start_xy = {-12, 4};
  w.start_yaw_rad = 0.0;
  w.ramp_path = {{24, 32}, {24, 34}, {28, 34}, {58, 34}, {62, 34}};
  w.ramp_half_width_m = 1.5;
  w.ramp_turnaround_radius_m = 3.5;
  return w;
}

World make_road_world(std::uint64_t seed, const RoadWorldOptions& options) {
  SceneBuilder b(SurfaceStyle::kOutdoor, seed);
  b.scene().lighting() = outdoor_lighting(options.snowy);
  const double L = options.length_m;
  b.add_ground(box(-60, -80, L + 60, 80), options.snowy ? Role::kSnow : Role::kGrass);
  RoadOptions road;
  road.snowy = options.snowy;
  b.add_road({-30, 0}, {L + 30, 0}, road);
  for (double x = 0.0; x <= L + 20; x += 20.0) {
    b.add_lamp_post({x, 4.3});
    b.add_lamp_post({x + 10.0, -4.3});
  }
  Rng& rng = b.rng();
  for (double x = 7.0; x <= L + 20; x += 15.0) {
    b.add_tree({x + rng.uniform(-2.0, 2.0), 5.8});
    b.add_tree({x + rng.uniform(-2.0, 2.0), -5.8});
  }
  for (double side : {1.0, -1.0}) {
    double x = -40.0 + rng.uniform(0.0, 10.0);
    while (x < L + 40) {
      const double len = rng.uniform(20.0, 60.0);
      const double depth = rng.uniform(10.0, 20.0);
      const double y0 = 12.0 + rng.uniform(0.0, 4.0);
      const double h = rng.uniform(6.0, 18.0);
      if (side > 0) b.add_building(box(x, y0, x + len, y0 + depth), h);
      else b.add_building(box(x, -y0 - depth, x + len, -y0), h);
      x += len + rng.uniform(4.0, 15.0);
    }
  }
  World w;
  w.scene = b.take();
  w.description = options.snowy ? "snowy straight road with curbs and buildings"
                                : "straight road with curbs, sidewalks and buildings";
  w.free_path = {{0, 0}, {L, 0}};
  w.free_path_closed = false;
  w.free_half_width_m = 3.2;
  w.start_xy = {0, 0};
  w.start_yaw_rad = 0.0;
  return w;
}

// ---------------------------------------------------------------------------------------------
// make_world_around_path

namespace {

double cross2(const Vector2d& a, const Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

double point_segment(const Vector2d& p, const Vector2d& a, const Vector2d& b) {
  const Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double s = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + s * ab - p).norm();
}

double segment_segment(const Vector2d& a, const Vector2d& b, const Vector2d& c, const Vector2d& d) {
  const double d1 = cross2(b - a, c - a), d2 = cross2(b - a, d - a);
  const double d3 = cross2(d - c, a - c), d4 = cross2(d - c, b - c);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) {
    return 0.0;
  }
  return std::min({point_segment(a, c, d), point_segment(b, c, d), point_segment(c, a, b),
                   point_segment(d, a, b)});
}

bool inside(const Vector2d& p, const std::array<Vector2d, 4>& poly) {
  bool in = false;
  for (std::size_t i = 0, j = 3; i < 4; j = i++) {
    if ((poly[i].y() > p.y()) != (poly[j].y() > p.y())) {
      const double x = poly[i].x() + (p.y() - poly[i].y()) * (poly[j].x() - poly[i].x()) /
                                         (poly[j].y() - poly[i].y());
      if (p.x() < x) in = !in;
    }
  }
  return in;
}

// Distance between a rectangle and a polyline (0 when they touch or overlap).
double rect_polyline(const std::array<Vector2d, 4>& rect, const std::vector<Vector2d>& path) {
  double d = std::numeric_limits<double>::infinity();
  for (const Vector2d& p : path) {
    if (inside(p, rect)) return 0.0;
  }
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    for (std::size_t k = 0; k < 4; ++k) {
      d = std::min(d, segment_segment(rect[k], rect[(k + 1) % 4], path[i], path[i + 1]));
    }
  }
  return d;
}

bool rects_overlap(const std::array<Vector2d, 4>& p, const std::array<Vector2d, 4>& q) {
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = 0; j < 4; ++j)
      if (segment_segment(p[i], p[(i + 1) % 4], q[j], q[(j + 1) % 4]) < 1e-9) return true;
  return inside(p[0], q) || inside(q[0], p);
}

// Douglas-Peucker simplification.
void simplify(const std::vector<Vector2d>& in, std::size_t i0, std::size_t i1, double tol,
              std::vector<bool>& keep) {
  if (i1 <= i0 + 1) return;
  double worst = -1.0;
  std::size_t k = i0;
  for (std::size_t i = i0 + 1; i < i1; ++i) {
    const double d = point_segment(in[i], in[i0], in[i1]);
    if (d > worst) {
      worst = d;
      k = i;
    }
  }
  if (worst > tol) {
    keep[k] = true;
    simplify(in, i0, k, tol, keep);
    simplify(in, k, i1, tol, keep);
  }
}

std::array<Vector2d, 4> rect_of(const Vector2d& a, const Vector2d& b, double off0, double off1) {
  const Vector2d dir = (b - a).normalized();
  const Vector2d n(-dir.y(), dir.x());
  return {a + n * off0, b + n * off0, b + n * off1, a + n * off1};
}

}  // namespace

World make_world_around_path(std::span<const Vector2d> path_in, SurfaceStyle style,
                             std::uint64_t seed, const AroundPathOptions& options) {
  if (path_in.size() < 2) {
    throw std::invalid_argument("make_world_around_path: need at least 2 path points");
  }
  const std::vector<Vector2d> original(path_in.begin(), path_in.end());
  // Simplify (tolerance kTol) and require kTol extra clearance against the simplified path.
  constexpr double kTol = 0.02, kMargin = 0.03;
  std::vector<bool> keep(original.size(), false);
  keep.front() = keep.back() = true;
  simplify(original, 0, original.size() - 1, kTol, keep);
  std::vector<Vector2d> path;
  for (std::size_t i = 0; i < original.size(); ++i) {
    if (keep[i] && (path.empty() || (original[i] - path.back()).norm() > 1e-9)) path.push_back(original[i]);
  }
  if (path.size() < 2) path = {original.front(), original.back() + Vector2d(1e-3, 0)};

  const bool outdoor = style == SurfaceStyle::kOutdoor;
  SceneBuilder b(style, seed);
  if (outdoor) b.scene().lighting() = outdoor_lighting(false);
  AlignedBox2d bounds;
  for (const Vector2d& p : original) bounds.extend(p);
  const double clear = options.clearance_m + kTol + kMargin;
  const double H = options.wall_height_m;
  const double thickness = outdoor ? 6.0 : 0.12;
  const double inner = clear + (outdoor ? 1.0 : 0.35);  // wall face distance from the path
  const double piece = outdoor ? 4.0 : 1.0;  // chord length along the offset curve (m)
  const double joint = std::min(thickness / 2, 0.3);  // chords overlap by this at joints

  AlignedBox2d area(bounds.min() - Vector2d(4.5, 4.5), bounds.max() + Vector2d(4.5, 4.5));
  b.add_ground(outdoor ? AlignedBox2d(area.min() - Vector2d(60, 60), area.max() + Vector2d(60, 60)) : area,
               outdoor ? Role::kPavement : Role::kFloor);
  if (!outdoor) {
    const AlignedBox2d room(bounds.min() - Vector2d(4, 4), bounds.max() + Vector2d(4, 4));
    b.add_ceiling(room, H);
    RoomOptions ro;
    ro.height_m = H;
    b.add_room(room, ro);
  }

  // Walls follow offset curves of the path on both sides: the path is resampled every 0.25 m,
  // offset along its (smoothed) normals to the wall's centre line, and cut into chords of about
  // `piece` metres. A chord becomes a wall piece when its footprint keeps `clear` from the path
  // and does not overlap a piece of another part of the layout; consecutive, collinear chords are
  // merged into one wall.
  std::vector<Vector2d> dense;
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const Vector2d a = path[i], c = path[i + 1];
    const int n = std::max(1, static_cast<int>(std::ceil((c - a).norm() / 0.25)));
    for (int k = 0; k < n; ++k) dense.push_back(a + (c - a) * (static_cast<double>(k) / n));
  }
  dense.push_back(path.back());
  // Extend both ends by 0.5 m so the corridor does not end exactly at the path's ends.
  {
    const Vector2d d0 = (dense[1] - dense[0]).normalized();
    const Vector2d d1 = (dense[dense.size() - 1] - dense[dense.size() - 2]).normalized();
    dense.insert(dense.begin(), dense.front() - 0.5 * d0);
    dense.push_back(dense.back() + 0.5 * d1);
  }
  std::vector<Vector2d> normals(dense.size());
  for (std::size_t i = 0; i < dense.size(); ++i) {
    const std::size_t i0 = i >= 2 ? i - 2 : 0, i1 = std::min(dense.size() - 1, i + 2);
    Vector2d tangent = dense[i1] - dense[i0];
    if (tangent.norm() < 1e-9) tangent = Vector2d(1, 0);
    tangent.normalize();
    normals[i] = Vector2d(-tangent.y(), tangent.x());
  }

  struct Piece {
    std::array<Vector2d, 4> rect;
    int curve;
    int index;
  };
  std::vector<Piece> accepted;
  const double mid_off = inner + thickness / 2;
  int curve_id = 0;
  for (double side : {1.0, -1.0}) {
    const int curve = curve_id++;
    std::vector<Vector2d> offset(dense.size());
    for (std::size_t i = 0; i < dense.size(); ++i) offset[i] = dense[i] + normals[i] * (side * mid_off);
    // Chord end points along the offset curve.
    std::vector<Vector2d> ends = {offset.front()};
    double acc = 0.0;
    for (std::size_t i = 1; i < offset.size(); ++i) {
      acc += (offset[i] - offset[i - 1]).norm();
      if (acc >= piece || i + 1 == offset.size()) {
        ends.push_back(offset[i]);
        acc = 0.0;
      }
    }
    // Accept chords, then merge runs.
    std::vector<bool> ok(ends.size() - 1, false);
    for (std::size_t k = 0; k + 1 < ends.size(); ++k) {
      const Vector2d p0 = ends[k], p1 = ends[k + 1];
      if ((p1 - p0).norm() < 0.05) continue;
      const Vector2d dir = (p1 - p0).normalized();
      const auto rect = rect_of(p0 - dir * joint, p1 + dir * joint, -thickness / 2, thickness / 2);
      bool good = rect_polyline(rect, path) >= clear;
      for (const Piece& q : accepted) {
        if (!good) break;
        const bool neighbour = q.curve == curve && std::abs(q.index - static_cast<int>(k)) <= 1;
        if (!neighbour && rects_overlap(rect, q.rect)) good = false;
      }
      if (good) {
        ok[k] = true;
        accepted.push_back({rect, curve, static_cast<int>(k)});
      }
    }
    auto emit = [&](const Vector2d& p0, const Vector2d& p1) {
      const Vector2d dir = (p1 - p0).normalized();
      const Vector2d nrm(-dir.y(), dir.x());
      // Overlap the joints a little (the chords meet at an angle on curves).
      const Vector2d q0 = p0 - dir * joint, q1 = p1 + dir * joint;
      WallOptions w;
      w.height_m = outdoor ? b.rng().uniform(6.0, 14.0) : H;
      w.thickness_m = thickness;
      w.material_variant = curve;
      // The face towards the path: the right face for walls on the path's left (side > 0).
      w.decorate_left = !outdoor && side < 0;
      w.decorate_right = !outdoor && side > 0;
      b.add_wall(q0, q1, w);
      // Regular style: small cabinets between the clearance line and the wall face.
      const double depth = inner - clear - 0.03;
      if (outdoor || style != SurfaceStyle::kRegular || depth < 0.2) return;
      const double span = (p1 - p0).norm();
      const Vector2d towards_path = nrm * (-side);
      for (double s = 0.3; s + 0.6 < span; s += b.rng().uniform(1.5, 3.5)) {
        const double fw = b.rng().uniform(0.4, 0.9);
        if (s + fw > span) break;
        const double back = thickness / 2 + 0.01;  // from the wall centre line to the face
        const Vector2d f0 = p0 + dir * s + towards_path * back;
        const Vector2d f1 = p0 + dir * (s + fw) + towards_path * back;
        const auto fr = rect_of(f0, f1, 0.0, -side * depth);
        if (rect_polyline(fr, path) < clear) continue;
        const Material m = b.material(Role::kFurniture, b.rng().uniform_int(0, 2));
        const Vector2d fc = (f0 + f1) / 2 + towards_path * (depth / 2);
        b.add_box(fc, {fw, depth, b.rng().uniform(0.4, 1.0)}, std::atan2(dir.y(), dir.x()), m, m,
                  0.0, "cabinet");
      }
    };
    // Runs of accepted chords; a run is merged greedily into straight walls as long as every
    // chord end stays within 1 cm of the merged segment (kMargin covers that).
    std::size_t k = 0;
    while (k < ok.size()) {
      if (!ok[k]) {
        ++k;
        continue;
      }
      const std::size_t start = k;
      std::size_t stop = k + 1;  // chords start..stop-1
      while (stop < ok.size() && ok[stop]) {
        bool straight = true;
        for (std::size_t j = start + 1; j <= stop && straight; ++j) {
          straight = point_segment(ends[j], ends[start], ends[stop + 1]) < 0.01;
        }
        if (!straight) break;
        ++stop;
      }
      emit(ends[start], ends[stop]);
      k = stop;
    }
  }

  World w;
  w.scene = b.take();
  w.description = "walls and furniture along a given path";
  w.free_path = original;
  w.free_path_closed = false;
  w.free_half_width_m = options.clearance_m;
  w.start_xy = original.front();
  const Vector2d d0 = path[1] - path[0];
  w.start_yaw_rad = std::atan2(d0.y(), d0.x());
  return w;
}

}  // namespace sim::render
