#pragma once
/// @file
/// Building blocks of simulated worlds (rooms, corridors, furniture, posters, buildings, roads, a
/// ramp, people and cars) and the ready-made layouts the scenarios use.
///
/// Conventions: world frame z up, floor at z = 0, metres and radians; a "yaw" or "heading" is
/// measured from +x towards +y. Everything random comes from the builder's seed (sim::render::Rng),
/// so a (layout, style, seed) triple always gives the same scene, byte for byte.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "sim/render/rng.hpp"
#include "sim/render/scene.hpp"

namespace sim::render {

/// Surface styles of the issue: how much visual texture the world offers.
enum class SurfaceStyle : std::uint8_t {
  kRegular,  ///< rich texture: tiled floor, wallpaper/brick, posters, bookshelves (many corners)
  kSparse,   ///< near-uniform walls and floor; only door frames, skirting, a few plain boxes:
             ///< point features starve, lines and planes remain
  kOutdoor,  ///< building faces 20-60 m long, pavement, asphalt; most beyond depth range
};

/// What a surface is for; SceneBuilder::material picks the texture for the builder's style.
enum class Role : std::uint8_t {
  kFloor, kWall, kCeiling, kCeilingLamp, kPoster, kShelf, kFurniture, kDoor, kDoorFrame, kSkirting,
  kFacade, kRoof, kAsphalt, kPavement, kCurb, kLaneMarking, kGrass, kSnow, kCardboard, kFoliage,
  kTrunk, kMetal,
  kRampDeck,       ///< a ramp's drivable deck (grooved concrete panels)
  kRetainingWall,  ///< the sides of a raised structure (brick)
  kParapet,        ///< low walls along a ramp or terrace edge (concrete)
  kPavers,         ///< a plaza's brick paving
};

/// A gap in a wall (a doorway), positioned along the wall.
struct Opening {
  double centre_m = 0.0;   ///< distance of the gap's centre from the wall's start point (m)
  double width_m = 0.9;    ///< clear width (m)
  double height_m = 2.05;  ///< clear height (m); a lintel fills the rest of the wall above it
};

/// Which side of the segment a -> b the wall's thickness occupies (looking from a to b).
enum class WallSide : std::uint8_t { kCentred, kLeft, kRight };

/// Options of SceneBuilder::add_wall.
struct WallOptions {
  double height_m = 2.6;      ///< (default 2.6 m)
  double thickness_m = 0.12;  ///< (default 0.12 m)
  WallSide side = WallSide::kCentred;
  std::vector<Opening> openings;
  bool decorate_left = true;   ///< skirting, door trims and (regular style) posters on the left face
  bool decorate_right = true;  ///< the same on the right face
  int material_variant = 0;    ///< which wall texture of the style (regular style has several)
};

/// A doorway in a room side, at a world coordinate.
struct RoomDoor {
  enum class Side : std::uint8_t { kSouth, kEast, kNorth, kWest } side = Side::kSouth;
  double at_m = 0.0;       ///< world x (south/north sides) or y (east/west sides) of its centre (m)
  double width_m = 0.9;    ///< (m)
  double height_m = 2.05;  ///< (m)
};

/// Options of SceneBuilder::add_room.
struct RoomOptions {
  double height_m = 2.6;
  double thickness_m = 0.12;
  /// false: the walls' inner faces lie on the box (a room you are inside of);
  /// true: their outer faces do (a block you drive around).
  bool walls_inward = false;
  std::vector<RoomDoor> doors;
  bool decorate_inside = true;
  bool decorate_outside = false;
  int material_variant = 0;
};

/// A ramp: rise over `length_m`, an optional flat platform, and the same descent, along a heading.
struct RampOptions {
  double length_m = 3.0;          ///< horizontal length of the incline (m)
  double width_m = 2.6;           ///< (m)
  double rise_m = 0.25;           ///< (m)
  double platform_length_m = 2.0; ///< flat top (m); 0 for none
  bool descent = true;            ///< a downward incline after the platform
};

/// A ramp up to a raised terrace (a plaza at a building entrance, a loading dock); see
/// SceneBuilder::add_ramped_terrace. In the builder's frame: u along the heading from the ramp's
/// foot, v to the left of the ramp's axis.
struct TerraceOptions {
  double ramp_length_m = 30.0;    ///< horizontal length of the incline, u in [0, L] (m)
  double ramp_width_m = 3.6;      ///< outer width of the ramp, parapets included (m)
  double rise_m = 3.0;            ///< height of the terrace (m)
  double terrace_length_m = 8.0;  ///< along the heading, u in [L, L + terrace_length_m] (m)
  double terrace_width_m = 8.0;   ///< across (m)
  double terrace_offset_m = 0.0;  ///< terrace centre's v (left of the ramp's axis) (m)
  double parapet_height_m = 0.7;  ///< above the deck (m)
  double parapet_thickness_m = 0.2;
  /// The terrace's right edge (v = offset - width / 2) stands against a wall (a building face):
  /// it gets neither a parapet nor a side face.
  bool right_edge_abuts = false;
};

/// A straight road with curbs, sidewalks and lane markings.
struct RoadOptions {
  double width_m = 7.0;           ///< asphalt width between the curbs (m)
  double curb_height_m = 0.12;
  double curb_width_m = 0.2;
  double sidewalk_width_m = 3.0;  ///< beyond each curb (m)
  bool markings = true;           ///< dashed centre line and edge lines
  bool snowy = false;             ///< snow on road, curbs and sidewalks; markings hidden
};

/// Assembles a Scene. Not thread-safe; cheap; throw it away after take().
class SceneBuilder {
 public:
  SceneBuilder(SurfaceStyle style, std::uint64_t seed);
  /// Continues an existing scene (e.g. to add dynamic obstacles to a ready-made world).
  SceneBuilder(Scene scene, SurfaceStyle style, std::uint64_t seed);

  SurfaceStyle style() const { return style_; }
  Rng& rng() { return rng_; }
  Scene& scene() { return scene_; }
  /// Moves the scene out; the builder is empty afterwards.
  Scene take() { return std::move(scene_); }

  /// The material for a role in this style; the same (role, variant) always returns the same
  /// texture (textures are generated on first use from the builder's seed).
  Material material(Role role, int variant = 0);

  /// A horizontal drivable surface over `area` at height z (floor, pavement, road...).
  ObjectId add_ground(const Eigen::AlignedBox2d& area, Role role = Role::kFloor, double z_m = 0.0);
  /// A ceiling over `area` at `height_m`, with lamp panels every few metres.
  ObjectId add_ceiling(const Eigen::AlignedBox2d& area, double height_m);
  /// A straight wall from a to b (xy, m) with doorways; the lintels, door trims, skirting and
  /// (regular style) posters come with it.
  void add_wall(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const WallOptions& options);
  /// Four walls around `box` (see RoomOptions::walls_inward).
  void add_room(const Eigen::AlignedBox2d& box, const RoomOptions& options);
  /// Two parallel walls `width_m` apart (inner faces) along a -> b, thickness outward.
  void add_corridor(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double width_m,
                    const WallOptions& options);

  /// A box of size (length along yaw, width, height) standing at z_bottom, centred at centre_xy.
  /// It gets an obstacle footprint when it rises above 5 cm (z_bottom + height > 0.05) and
  /// starts below 2 m.
  ObjectId add_box(const Eigen::Vector2d& centre_xy, const Eigen::Vector3d& size, double yaw_rad,
                   const Material& sides, const Material& top, double z_bottom_m = 0.0,
                   const std::string& name = "box");
  /// A bookshelf (regular style) or plain cabinet (sparse); its front faces +x of its yaw.
  ObjectId add_shelf(const Eigen::Vector2d& centre_xy, double width_m, double depth_m,
                     double height_m, double yaw_rad);
  /// A table with a top of `size` (x, y) at `height_m`, as a top slab and four legs.
  ObjectId add_table(const Eigen::Vector2d& centre_xy, const Eigen::Vector2d& size,
                     double height_m, double yaw_rad);
  /// A poster (decal) centred at `centre`, on a vertical wall whose outward normal is `normal`.
  void add_poster(const Eigen::Vector3d& centre, const Eigen::Vector2d& normal_xy, double width_m,
                  double height_m);
  /// A building: facade-textured box with a roof.
  ObjectId add_building(const Eigen::AlignedBox2d& footprint, double height_m);
  /// A ramp starting at start_xy (bottom edge centre) going up along heading_rad; drivable
  /// (SurfaceKind::kGround), no obstacle footprint.
  void add_ramp(const Eigen::Vector2d& start_xy, double heading_rad, const RampOptions& options);
  /// A ramp up to a terrace (see TerraceOptions for the frame u, v): the deck rises linearly
  /// from z = 0 at u = 0 to rise_m at u = L over |v| <= ramp_width_m / 2; the terrace top is flat
  /// at z = rise_m. Both are drivable (SurfaceKind::kGround, faces whose edges meet exactly, so
  /// Scene::ground_height is continuous). The structure's sides are walls from the ground up,
  /// without footprint; the parapets are boxes standing on the deck (rising with it) with
  /// obstacle footprints: along both sides of the ramp (inner faces at |v| = ramp_width_m / 2 -
  /// parapet_thickness_m) and on the terrace's edges, inside its outline, except the ramp's mouth
  /// (and the right edge when right_edge_abuts). So the only way on is up the ramp from its foot,
  /// and the free width is ramp_width_m - 2 parapet_thickness_m all the way up and into the
  /// terrace. Throws std::invalid_argument when the ramp is wider than the terrace's edge or a
  /// size is not positive.
  void add_ramped_terrace(const Eigen::Vector2d& start_xy, double heading_rad,
                          const TerraceOptions& options);
  /// A road from a to b (centre line) with curbs (obstacles) and sidewalks.
  void add_road(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const RoadOptions& options);
  /// Street furniture.
  ObjectId add_lamp_post(const Eigen::Vector2d& xy, double height_m = 4.0);
  ObjectId add_tree(const Eigen::Vector2d& xy);
  ObjectId add_bench(const Eigen::Vector2d& xy, double yaw_rad);

  /// A person (legs, torso, head boxes: footprint 0.3 x 0.5 m along x/y, 1.72 m tall) with
  /// clothing textures, moving as `motion`.
  ObjectId add_person(const Motion& motion);
  /// A car (body 4.2 x 1.8 x 0.95 m on which a 2.3 x 1.6 x 0.55 m cabin sits: 1.5 m tall),
  /// moving as `motion`.
  ObjectId add_car(const Motion& motion);
  /// A cardboard box obstacle of `size` (x, y, z) with its own motion (Motion::appearing).
  ObjectId add_box_obstacle(const Motion& motion, const Eigen::Vector3d& size);
  /// A static car (e.g. parked at the roadside), same shape as add_car.
  ObjectId add_parked_car(const Eigen::Vector2d& xy, double yaw_rad);

 private:
  Object person_object();
  Object car_object();
  ObjectId add_faces(std::string name, std::vector<Face> faces,
                     std::vector<Eigen::Vector2d> footprint);
  void wall_decorations(const Eigen::Vector2d& a, const Eigen::Vector2d& dir, double length,
                        const Eigen::Vector2d& face_normal, double face_offset,
                        const WallOptions& options);
  Texture generate(Role role, int variant, Material& material);

  SurfaceStyle style_;
  std::uint64_t seed_;
  Rng rng_;
  Scene scene_;
  std::map<std::pair<int, int>, Material> materials_;
  int poster_count_ = 0;
  int furniture_count_ = 0;
  int building_count_ = 0;
  int person_count_ = 0;
  int car_count_ = 0;
  int box_count_ = 0;
};

/// Dynamic obstacles for a ready-made world (a thin wrapper of SceneBuilder; `seed` picks the
/// clothing / paint colours).
ObjectId add_person(Scene& scene, const Motion& motion, std::uint64_t seed);
ObjectId add_car(Scene& scene, const Motion& motion, std::uint64_t seed);
ObjectId add_box_obstacle(Scene& scene, const Motion& motion, const Eigen::Vector3d& size,
                          std::uint64_t seed);

/// A ready-made world and where a robot may drive in it.
struct World {
  Scene scene;
  std::string description;
  /// Centre line of the region guaranteed free of static obstacles (world xy, m): every point of
  /// it has Scene::clearance >= free_half_width_m (at t with no dynamic obstacle present), i.e.
  /// a disc robot of radius r following it keeps free_half_width_m - r from every static one.
  std::vector<Eigen::Vector2d> free_path;
  bool free_path_closed = true;  ///< the last point connects back to the first
  double free_half_width_m = 0.0;
  Eigen::Vector2d start_xy = Eigen::Vector2d::Zero();  ///< a suggested start on free_path
  double start_yaw_rad = 0.0;                          ///< facing along free_path
  /// A route up a ramp onto a raised terrace (the outdoor world; empty in the others): the centre
  /// line (world xy, m; open) from a point of free_path to the terrace centre. Every point of it
  /// has Scene::clearance >= ramp_half_width_m, and Scene::ground_height along it is continuous
  /// (flat, then linear up the incline, then flat on the terrace). See make_outdoor_world.
  std::vector<Eigen::Vector2d> ramp_path;
  double ramp_half_width_m = 0.0;
  /// Radius of the disc around ramp_path.back() free of static obstacles (m): room to turn in
  /// place and drive back down.
  double ramp_turnaround_radius_m = 0.0;
};

/// Indoor world, 10 x 8 m (regular or sparse style; kOutdoor is treated as kRegular).
///
/// Layout (world xy, m; walls 2.6 m high, ceiling at 2.6 m):
/// - outer room: inner wall faces at x = +-5, y = +-4 (floor covers [-5.5, 5.5] x [-4.5, 4.5]);
/// - central block: outer wall faces at x = +-2.5, y = +-1.5, doors 0.9 m wide at x = 0 in its
///   south and north walls; a table and shelves inside;
/// - four partition walls centred on x = +-2.5 from the block to the outer wall (|y| in
///   [1.5, 4]), each with a 1.6 m wide, 2.1 m high doorway centred on y = +-2.5; they split the
///   ring into a north room, a south room and east and west halls;
/// - furniture (shelves, cabinets, boxes, plants) only in the 0.6 m strips along the outer walls
///   (|x| >= 4.4 or |y| >= 3.4) and inside the central block; posters and doors are decals.
/// Free driving: the rectangular loop through the four doorways with centre-line corners
/// (-3.5, -2.5), (3.5, -2.5), (3.5, 2.5), (-3.5, 2.5); free_half_width_m = 0.75 (0.8 m to the
/// doorway jambs, 0.9 m to the furniture strips, 1.0 m to the central block). Start (0, -2.5)
/// heading +x (the loop runs counter-clockwise).
World make_indoor_world(SurfaceStyle style, std::uint64_t seed);

/// Options of make_alias_world.
struct AliasWorldOptions {
  static constexpr double kRoomPitchM = 3.6;  ///< room k spans x in [3.6 k, 3.6 (k + 1)]
  int rooms = 3;                              ///< (default 3; at least 2)
};

/// Identical rooms in a row, for perceptual aliasing (regular or sparse style; kOutdoor is
/// treated as kRegular). Room 0 is built once and copied: rooms 1.. are the same faces,
/// textures and texture mapping moved by 3.6 m along x, so a camera at the same pose relative
/// to two rooms sees the same picture of them.
///
/// Layout (world xy, m; walls 2.6 m high, ceilings at 2.6 m): room k's inner wall faces at
/// x = 3.6 k + 0.12 and 3.6 (k + 1) - 0.12, y = +-1.68; walls 0.12 m thick outward, so two
/// neighbours are separated by a 0.24 m wall centred on x = 3.6 k; doorways 1.2 m wide and
/// 2.05 m high centred on y = 0 in every room's west and east walls; furniture in the 0.6 m
/// strips along the walls (clear of the doorways). The outermost doorways open into closed
/// vestibules 0.6 m deep. Each room has its own floor, copied with the room, so the floors look
/// alike too. Free driving: the segment (0.9, 0) -> (3.6 n - 0.9, 0), open,
/// free_half_width_m = 0.45 (0.6 m to the doorway jambs, 0.78 m to the end walls, 1.0 m to the
/// furniture strips). Start (0.9, 0) heading +x.
World make_alias_world(SurfaceStyle style, std::uint64_t seed, const AliasWorldOptions& options = {});

/// Outdoor world (outdoor style): a 40 x 20 m building in a block of buildings, a road, a small
/// ramp, and a 3 m ramp up to a terrace at a building entrance.
///
/// Layout (world xy, m): pavement ground over [-120, 120] x [-80, 100];
/// - main building [-20, 20] x [8, 28], 12 m high;
/// - road along x, asphalt y in [-7, 0], curbs 0.12 m high at y in [0, 0.2] and [-7.2, -7];
///   parked cars on it at y ~ -5.5;
/// - buildings [-45, -12] x [-40, -12], [-8, 16] x [-34, -12], [20, 60] x [-38, -12] south of the
///   road; [-70, -34] x [6, 40] west; [-30, 30] x [44, 60] north; [46, 66] x [10, 30] east;
/// - lamp posts at y = 1 (every 12 m), benches at y = 7, trees at y = 38 and x = -30;
/// - the ramp: up along +x from x = 30 to 33 (rise 0.25 m), platform to x = 35, down to x = 38,
///   y in [2.7, 5.3]; drivable, not an obstacle (Scene::ground_height gives its height).
/// - the terrace ramp (SceneBuilder::add_ramped_terrace, heading +x, axis y = 34): the deck
///   rises linearly from z = 0 at x = 28 to z = 3.0 at x = 58 (10 %, 5.7 deg) over y in
///   [32.2, 35.8]; the terrace (plaza) [58, 66] x [30, 38] is flat at z = 3.0, its south edge
///   against the north face (y = 30) of the east building [46, 66] x [10, 30], with a double door
///   (decal) centred on x = 62 at z in [3.0, 5.2]. Parapets 0.7 m high and 0.2 m thick (obstacle
///   footprints): along the ramp at y in [32.2, 32.4] and [35.6, 35.8] for x in [28, 58]; on the
///   terrace at x in [65.8, 66] (east), y in [37.8, 38] (north, x in [58, 65.8]) and x in
///   [58, 58.2] for y in [30, 32.4] and [35.6, 37.8] (west, beside the ramp's mouth). Free width
///   3.2 m (y in [32.4, 35.6]) from the foot onto the terrace.
/// Free driving: the loop around the main building with centre-line corners (-24, 4), (24, 4),
/// (24, 32), (-24, 32); free_half_width_m = 2.0. The ramp lane continues the south side: the
/// segment (24, 4) -> (42, 4) is free within 1.3 m (the ramp is on it). Start (-12, 4) heading +x.
/// Terrace route: ramp_path = (24, 32) (the loop's north-east corner), (24, 34), (28, 34) (the
/// foot), (58, 34) (the top), (62, 34) (the terrace centre); ramp_half_width_m = 1.5 (1.6 m to
/// the parapets); ramp_turnaround_radius_m = 3.5 (3.8 m from the terrace centre to its parapets,
/// 4.0 m to the building). Scene::ground_height on it: 0 up to x = 28, 0.1 (x - 28) on the
/// incline, exactly 3.0 from x = 58 on.
World make_outdoor_world(std::uint64_t seed);

/// Options of make_road_world.
struct RoadWorldOptions {
  double length_m = 150.0;  ///< drivable length along +x (m)
  bool snowy = false;       ///< white low-texture ground: snow on road, sidewalks and fields
};

/// A straight road along +x for the dynamic-obstacle scenes and the snowy road.
///
/// Layout (world xy, m): asphalt y in [-3.5, 3.5] for x in [-30, length + 30], curbs
/// (0.12 m) at |y| in [3.5, 3.7], sidewalks to |y| = 6.7, lamp posts at |y| = 4.3 every 20 m,
/// trees at |y| = 5.8, buildings (faces 20-60 m long, 6-18 m high) at |y| >= 12, ground
/// (grass or snow) to |y| = 80. Free driving: the segment (0, 0) -> (length, 0), open, with
/// free_half_width_m = 3.2 (static obstacles only: add people, cars and boxes with add_person,
/// add_car, add_box_obstacle). Start (0, 0) heading +x.
World make_road_world(std::uint64_t seed, const RoadWorldOptions& options = {});

/// Options of make_world_around_path.
struct AroundPathOptions {
  double clearance_m = 1.0;  ///< minimum distance from the path to any obstacle footprint (m)
  double wall_height_m = 2.6;
};

/// Walls and furniture along both sides of a 2D path (e.g. a recorded trajectory), every obstacle
/// footprint at >= clearance_m from every point of the path; a floor under everything and an
/// enclosing wall 4 m beyond the path's bounding box (indoor styles; kOutdoor: building faces,
/// pavement, no enclosure). free_path = path (open), free_half_width_m = clearance_m.
/// Throws std::invalid_argument for fewer than 2 points.
World make_world_around_path(std::span<const Eigen::Vector2d> path, SurfaceStyle style,
                             std::uint64_t seed, const AroundPathOptions& options = {});

}  // namespace sim::render
