#include "sim/scenario.hpp"

#include <cmath>
#include <stdexcept>

#include "sim/path_builder.hpp"

namespace sim {
namespace {

using render::SurfaceStyle;
using Eigen::Vector2d;

constexpr double kQuarter = M_PI / 2.0;

// The indoor loop of make_indoor_world: centre-line corners (+-3.5, +-2.5), start (0, -2.5)
// facing +x, counter-clockwise.
const std::vector<Vector2d> kIndoorLoop = {{3.5, -2.5}, {3.5, 2.5}, {-3.5, 2.5}, {-3.5, -2.5}, {0.0, -2.5}};

MotionLimits indoor_limits() {
  MotionLimits l;
  l.cruise_mps = 0.4;
  return l;
}

// Straight ahead for `length`, weaving: symmetric S-bends of radius r and angle a (left, right,
// left) that end on the straight's line, facing along it; the rest straight.
void weave(PathBuilder& b, double length, double r = 1.2, double a = 25.0 * M_PI / 180.0) {
  const double bend = 4.0 * r * std::sin(a);  // forward length of one weave
  const int n = static_cast<int>(length / bend);
  const double rest = length - n * bend;
  b.straight(0.5 * rest);
  for (int i = 0; i < n; ++i) b.arc(r, a).arc(r, -2.0 * a).arc(r, a);
  b.straight(0.5 * rest);
}

struct Built {
  std::shared_ptr<render::World> world;
  std::vector<PlanarPose> path;
  WorldOptions options;
  double preview_time_s = -1.0;
};

// Camera tilt below the horizontal: the paper's 33 deg (regular indoor, outdoor) and 42 deg
// (sparse indoor). On the road scenes the camera looks further ahead (15 deg), so that moving
// obstacles are in view before they are close: at 33 deg it sees the floor only out to ~2.6 m.
constexpr double kTiltRegularDeg = 33.0;
constexpr double kTiltSparseDeg = 42.0;
constexpr double kTiltRoadDeg = 15.0;

Built indoor(SurfaceStyle style, std::uint64_t seed, const std::string& motion) {
  Built out;
  out.world = std::make_shared<render::World>(render::make_indoor_world(style, seed));
  out.options.camera.tilt_down_deg = style == SurfaceStyle::kSparse ? kTiltSparseDeg : kTiltRegularDeg;
  PathBuilder b(out.world->start_xy, out.world->start_yaw_rad, indoor_limits());
  b.wait(2.0);
  if (motion == "quad") {
    b.polyline(kIndoorLoop, 0.6);
  } else if (motion == "splay") {
    // The loop with every straight woven: a path that keeps swinging the view left and right.
    weave(b, 3.5 - 0.6);
    b.arc(0.6, kQuarter);
    weave(b, 5.0 - 1.2);
    b.arc(0.6, kQuarter);
    weave(b, 7.0 - 1.2);
    b.arc(0.6, kQuarter);
    weave(b, 5.0 - 1.2);
    b.arc(0.6, kQuarter);
    weave(b, 3.5 - 0.6);
  } else {  // twist: straight edges, and at each corner a full turn in place before turning
    b.straight(3.5).spin(2.0 * M_PI + kQuarter);
    b.straight(5.0).spin(-2.0 * M_PI + kQuarter);
    b.straight(7.0).spin(2.0 * M_PI + kQuarter);
    b.straight(5.0).spin(kQuarter);
    b.straight(3.5);
  }
  b.wait(2.0);
  out.path = b.build();
  return out;
}

// Three identical rooms in a row (render::make_alias_world): east along y = 0 through all three,
// a half turn in place in the last, back west through all three, a half turn in the first, and
// east again through the first room: the last leg revisits room 0 as the first leg saw it
// (true loops), while every leg passes rooms that look exactly like it 3.6 and 7.2 m away.
Built alias(std::uint64_t seed) {
  Built out;
  out.world = std::make_shared<render::World>(render::make_alias_world(SurfaceStyle::kRegular, seed));
  out.options.camera.tilt_down_deg = kTiltRegularDeg;
  const double leg = out.world->free_path.back().x() - out.world->free_path.front().x();  // 9 m
  PathBuilder b(out.world->start_xy, out.world->start_yaw_rad, indoor_limits());
  b.wait(2.0).straight(leg).spin(M_PI).straight(leg).spin(-M_PI).straight(1.8).wait(2.0);
  out.path = b.build();
  out.preview_time_s = 27.5;  // in the half turn in room 2, facing the north wall
  return out;
}

Built outdoor(std::uint64_t seed, const std::string& motion) {
  Built out;
  out.world = std::make_shared<render::World>(render::make_outdoor_world(seed));
  out.options.camera.tilt_down_deg = kTiltRegularDeg;
  MotionLimits l;
  l.cruise_mps = 1.2;
  l.accel_mps2 = 0.5;
  if (motion == "spacious") {
    // Around the 40 x 20 m main building: centre line 4 m from its faces.
    PathBuilder b({-12.0, 4.0}, 0.0, l);
    b.wait(2.0).polyline({{24, 4}, {24, 32}, {-24, 32}, {-24, 4}, {-12, 4}}, 3.0).wait(2.0);
    out.path = b.build();
  } else if (motion == "cuboid") {
    // Around the block [-8, 16] x [-34, -12] south of the road, 2 m from its faces, through the
    // 4 m gaps to its neighbours.
    l.cruise_mps = 1.0;
    PathBuilder b({4.0, -10.0}, M_PI, l);
    b.wait(2.0).polyline({{-10, -10}, {-10, -36}, {18, -36}, {18, -10}, {4, -10}}, 1.5).wait(2.0);
    out.path = b.build();
  } else {  // 3D: from the loop's east side up the 3 m ramp to the terrace, and back down
    l.cruise_mps = 1.0;
    const auto& route = out.world->ramp_path;  // (24, 32) -> ... -> terrace centre
    if (route.size() < 2) throw std::logic_error("od_3D: the outdoor world has no ramp route");
    const Vector2d start(route.front().x(), route.front().y() - 4.0);
    PathBuilder b(start, kQuarter, l);
    b.wait(2.0).polyline(route, 1.0).spin(M_PI);
    std::vector<Vector2d> back(route.rbegin() + 1, route.rend());
    back.push_back(start);
    b.polyline(back, 1.0).spin(M_PI).wait(2.0);
    out.path = b.build();
    out.preview_time_s = 24.0;  // on the incline
  }
  return out;
}

Built road(std::uint64_t seed, const std::string& motion) {
  Built out;
  render::RoadWorldOptions ro;
  ro.length_m = 120.0;
  ro.snowy = motion == "snow";
  auto world = std::make_shared<render::World>(render::make_road_world(seed, ro));
  const api::Time t0 = WorldOptions{}.start_time;
  MotionLimits l;
  l.cruise_mps = 0.8;
  l.accel_mps2 = 0.4;
  out.options.camera.tilt_down_deg = kTiltRoadDeg;
  if (motion == "person") {
    // The robot drives 30 m in the right lane (y = -1); a person walks across the road at
    // x = 15 m, crossing the robot's lane when the robot is ~2.7 m short of it.
    PathBuilder b({0.0, -1.0}, 0.0, l);
    b.wait(2.0).straight(30.0).wait(2.0);
    out.path = b.build();
    render::add_person(world->scene, render::Motion::constant_velocity({15.0, -6.0}, kQuarter, 1.2, t0 + 14.25), seed);
    out.preview_time_s = 17.5;
  } else if (motion == "car") {
    // A car pulls away from rest in the other lane ahead of the robot and accelerates to 10 m/s.
    PathBuilder b({0.0, -1.5}, 0.0, l);
    b.wait(2.0).straight(30.0).wait(2.0);
    out.path = b.build();
    render::add_car(world->scene, render::Motion::accelerating({14.0, 1.75}, 0.0, 1.5, 10.0, t0 + 8.0), seed);
    out.preview_time_s = 9.0;
  } else {  // snow: hard accelerations on a low-friction road, boxes appearing beside the lane
    l.accel_mps2 = 1.5;  // more than the snow's traction (0.12 g = 1.2 m/s^2): the wheels spin
    l.cruise_mps = 1.2;
    PathBuilder b({0.0, -1.0}, 0.0, l);
    b.wait(2.0).straight(20.0).cruise(0.4).straight(8.0).cruise(1.2).straight(20.0).wait(2.0);
    out.path = b.build();
    render::add_box_obstacle(world->scene, render::Motion::appearing({30.0, 1.5}, 0.3, t0 + 12.0), {0.6, 0.5, 0.5}, seed);
    render::add_box_obstacle(world->scene, render::Motion::appearing({42.0, -2.8}, -0.2, t0 + 20.0), {0.5, 0.5, 0.4}, seed + 1);
    out.preview_time_s = 13.0;
    out.options.floor_friction = [](double x, double y) {
      return (std::abs(y) < 3.5 && x > 5.0 && x < 60.0) ? 0.12 : 0.5;
    };
  }
  out.world = std::move(world);
  return out;
}

// Straight-line poses accelerating (or braking) at `accel` over `seconds` from `p` at speed v0,
// at 100 Hz, times from t0 (exclusive) to t0 + seconds (inclusive).
void ramp(std::vector<PlanarPose>& out, double t0, Vector2d p, double yaw, double v0, double accel,
          double seconds) {
  const Vector2d dir(std::cos(yaw), std::sin(yaw));
  const int n = std::max(1, static_cast<int>(std::ceil(seconds / 0.01)));
  for (int i = 1; i <= n; ++i) {
    const double t = seconds * i / n;
    const Vector2d q = p + dir * (v0 * t + 0.5 * accel * t * t);
    out.push_back({t0 + t, q.x(), q.y(), yaw});
  }
}

Built follow(const ScenarioOptions& options) {
  if (options.follow_trajectory.size() < 3) {
    throw std::invalid_argument("follow: needs a trajectory (--trajectory FILE) of at least 3 poses");
  }
  // The recorded path as it is; when it starts (or ends) in motion, a straight lead-in from rest
  // (lead-out to rest) along its first (last) heading is added, because the robot starts and
  // ends standing. The recorded part itself is not altered: if it asks for more than the robot
  // can do, the recorder reports it.
  constexpr double kRampAccel = 0.3;  // m/s^2
  const ReferencePath ref = ReferencePath::from_stamped(options.follow_trajectory);
  const PathReference first = ref.at(0.0), last = ref.at(ref.duration_s());
  Built out;
  double t = 0.0;
  const double v0 = std::max(0.0, first.v_mps);
  const double lead_in = v0 / kRampAccel;
  const Vector2d dir0(std::cos(first.yaw_rad), std::sin(first.yaw_rad));
  const Vector2d p0 = Vector2d(ref.poses().front().x_m, ref.poses().front().y_m) -
                      dir0 * (0.5 * kRampAccel * lead_in * lead_in);
  out.path.push_back({0.0, p0.x(), p0.y(), first.yaw_rad});
  for (t = 0.01; t < 2.0; t += 0.01) out.path.push_back({t, p0.x(), p0.y(), first.yaw_rad});
  t = 2.0;
  if (lead_in > 0.0) ramp(out.path, t, p0, first.yaw_rad, 0.0, kRampAccel, lead_in);
  t += lead_in;
  for (std::size_t i = 1; i < ref.poses().size(); ++i) {
    const PlanarPose& p = ref.poses()[i];
    out.path.push_back({t + p.t_s, p.x_m, p.y_m, p.yaw_rad});
  }
  t += ref.duration_s();
  const double v1 = std::max(0.0, last.v_mps);
  if (v1 > 0.0) {
    const PlanarPose& end = ref.poses().back();
    ramp(out.path, t, {end.x_m, end.y_m}, last.yaw_rad, v1, -kRampAccel, v1 / kRampAccel);
  }
  std::vector<Vector2d> xy;
  for (const auto& p : out.path) xy.emplace_back(p.x_m, p.y_m);
  out.world = std::make_shared<render::World>(
      render::make_world_around_path(xy, options.follow_style, options.seed));
  return out;
}

}  // namespace

const std::vector<ScenarioInfo>& scenario_catalog() {
  static const std::vector<ScenarioInfo> catalog = {
      {"in_ge_quad", "regular indoor: a rectangular loop through four rooms, back to the start"},
      {"in_ge_splay", "regular indoor: the loop with weaving straights"},
      {"in_ge_twist", "regular indoor: the loop with a full turn in place at every corner"},
      {"in_sp_quad", "sparse indoor (few point features): the rectangular loop"},
      {"in_sp_splay", "sparse indoor: the loop with weaving straights"},
      {"in_sp_twist", "sparse indoor: the loop with turns in place"},
      {"in_sp_slip", "sparse indoor: the rectangular loop with six injected wheel slips"},
      {"in_alias", "regular indoor, three identical rooms in a row: through all, back, and into the first again"},
      {"od_spacious", "outdoor: a 147 m loop around a 40 x 20 m building"},
      {"od_cuboid", "outdoor: a 105 m loop around a block between buildings"},
      {"od_3D", "outdoor: up a 30 m ramp to a terrace 3 m higher, and back down"},
      {"dyn_person", "road: driving 30 m while a person walks across the road ahead"},
      {"dyn_car", "road: driving 30 m while a car pulls away and accelerates in the other lane"},
      {"snow_road", "snowy road: hard accelerations on low friction spin the wheels; boxes appear"},
      {"follow", "drives a recorded trajectory (--trajectory FILE) through a world built around it"},
  };
  return catalog;
}

render::SurfaceStyle parse_style(std::string_view text) {
  if (text == "regular") return SurfaceStyle::kRegular;
  if (text == "sparse") return SurfaceStyle::kSparse;
  if (text == "outdoor") return SurfaceStyle::kOutdoor;
  throw std::invalid_argument("unknown style '" + std::string(text) + "' (regular, sparse, outdoor)");
}

Scenario make_scenario(std::string_view name, const ScenarioOptions& options) {
  Built b;
  const std::string n(name);
  if (n == "in_ge_quad") b = indoor(SurfaceStyle::kRegular, options.seed, "quad");
  else if (n == "in_ge_splay") b = indoor(SurfaceStyle::kRegular, options.seed, "splay");
  else if (n == "in_ge_twist") b = indoor(SurfaceStyle::kRegular, options.seed, "twist");
  else if (n == "in_sp_quad") b = indoor(SurfaceStyle::kSparse, options.seed, "quad");
  else if (n == "in_sp_splay") b = indoor(SurfaceStyle::kSparse, options.seed, "splay");
  else if (n == "in_sp_twist") b = indoor(SurfaceStyle::kSparse, options.seed, "twist");
  else if (n == "in_sp_slip") {
    b = indoor(SurfaceStyle::kSparse, options.seed, "quad");
    // Six slips of different wheels, ratios and lengths, spread over the loop.
    b.options.slip_events = {{8.0, 9.0, {0.5, 0.0}},    {17.0, 17.8, {0.0, 0.4}},
                             {26.0, 27.2, {0.4, 0.25}}, {36.0, 36.7, {-0.3, 0.0}},
                             {47.0, 48.0, {0.0, 0.6}},  {58.0, 59.5, {0.45, 0.0}}};
  } else if (n == "in_alias") b = alias(options.seed);
  else if (n == "od_spacious") b = outdoor(options.seed, "spacious");
  else if (n == "od_cuboid") b = outdoor(options.seed, "cuboid");
  else if (n == "od_3D") b = outdoor(options.seed, "3d");
  else if (n == "dyn_person") b = road(options.seed, "person");
  else if (n == "dyn_car") b = road(options.seed, "car");
  else if (n == "snow_road") b = road(options.seed, "snow");
  else if (n == "follow") b = follow(options);
  else {
    std::string known;
    for (const auto& s : scenario_catalog()) known += (known.empty() ? "" : ", ") + s.name;
    throw std::invalid_argument("unknown scenario '" + n + "' (known: " + known + ")");
  }
  Scenario s;
  s.name = n;
  for (const auto& info : scenario_catalog()) {
    if (info.name == n) s.description = info.description;
  }
  s.path = std::move(b.path);
  s.duration_s = s.path.back().t_s;
  s.preview_time_s = b.preview_time_s;
  s.world_options = std::move(b.options);
  s.world_options.seed = options.seed;
  const std::shared_ptr<const render::World> world = b.world;
  s.world_options.floor_height_m = [world](double x, double y) {
    return world->scene.ground_height({x, y}).value_or(0.0);
  };
  s.world = world;
  return s;
}

}  // namespace sim
