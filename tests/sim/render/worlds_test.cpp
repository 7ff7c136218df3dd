#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <utility>

#include "sim/render/renderer.hpp"
#include "sim/render/scene_builder.hpp"

namespace sim::render {
namespace {

using Eigen::Vector2d;

// Minimum clearance along a polyline, sampled every 2 cm; also checks points offset sideways by
// up to half_width: none may be inside an obstacle.
double min_clearance_along(const Scene& scene, std::vector<Vector2d> path, bool closed,
                           double half_width, int* inside_count) {
  if (closed) path.push_back(path.front());
  double worst = std::numeric_limits<double>::infinity();
  *inside_count = 0;
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const Vector2d a = path[i], b = path[i + 1];
    const double len = (b - a).norm();
    const Vector2d dir = (b - a) / len, n(-dir.y(), dir.x());
    for (double s = 0.0; s <= len; s += 0.02) {
      const Vector2d p = a + dir * s;
      worst = std::min(worst, scene.clearance(p, api::Time()));
      for (double off : {-half_width, half_width}) {
        *inside_count += scene.clearance(p + n * off, api::Time()) <= 0.0;
      }
    }
  }
  return worst;
}

void expect_free(const World& w, double extra_clearance = 0.0) {
  int inside = 0;
  const double c = min_clearance_along(w.scene, w.free_path, w.free_path_closed,
                                       w.free_half_width_m, &inside);
  EXPECT_GE(c, w.free_half_width_m + extra_clearance) << w.description;
  EXPECT_EQ(inside, 0) << w.description;
}

TEST(SceneWorldsTest, IndoorLoopIsFreeInBothStyles) {
  for (SurfaceStyle style : {SurfaceStyle::kRegular, SurfaceStyle::kSparse}) {
    for (std::uint64_t seed : {1u, 2u, 3u, 4u}) {
      const World w = make_indoor_world(style, seed);
      ASSERT_EQ(w.free_path.size(), 4u);
      EXPECT_EQ(w.free_path[0], Vector2d(-3.5, -2.5));
      EXPECT_EQ(w.free_path[2], Vector2d(3.5, 2.5));
      EXPECT_DOUBLE_EQ(w.free_half_width_m, 0.75);
      expect_free(w);
      EXPECT_GT(w.scene.clearance(w.start_xy, api::Time()), 0.75);
      // The documented geometry: doorway jambs 0.8 m from the centre line; the central block's
      // 0.9 m doors at x = 0.
      EXPECT_NEAR(w.scene.clearance({2.5, 2.5}, api::Time()), 0.8, 1e-9);
      EXPECT_NEAR(w.scene.clearance({0.0, 1.44}, api::Time()), 0.45, 1e-9);
      EXPECT_NEAR(w.scene.clearance({0.0, -1.44}, api::Time()), 0.45, 1e-9);
    }
  }
}

TEST(SceneWorldsTest, IndoorStylesDifferInDetail) {
  const World regular = make_indoor_world(SurfaceStyle::kRegular, 1);
  const World sparse = make_indoor_world(SurfaceStyle::kSparse, 1);
  EXPECT_GT(regular.scene.static_face_count(), sparse.scene.static_face_count() + 100);
  EXPECT_GT(regular.scene.texture_count(), 2 * sparse.scene.texture_count());
}

// Fraction of pixels whose colour differs by at most 2 levels on every channel and whose depth
// differs by at most 1 mm, between two frames of the same size.
double fraction_alike(const RenderedFrame& a, const RenderedFrame& b) {
  const auto& ca = *a.color.data;
  const auto& cb = *b.color.data;
  const auto& da = *a.depth.data;
  const auto& db = *b.depth.data;
  const std::size_t pixels = static_cast<std::size_t>(a.color.width) * static_cast<std::size_t>(a.color.height);
  std::size_t same = 0;
  for (std::size_t i = 0; i < pixels; ++i) {
    bool ok = true;
    for (std::size_t c = 0; c < 3; ++c) ok = ok && std::abs(int(ca[3 * i + c]) - int(cb[3 * i + c])) <= 2;
    const int za = da[2 * i] | (da[2 * i + 1] << 8), zb = db[2 * i] | (db[2 * i + 1] << 8);
    ok = ok && std::abs(za - zb) <= 5;  // 5000 units per metre
    same += ok;
  }
  return static_cast<double>(same) / static_cast<double>(pixels);
}

TEST(SceneWorldsTest, AliasRoomsLookExactlyAlike) {
  const World w = make_alias_world(SurfaceStyle::kRegular, 1);
  expect_free(w);
  EXPECT_NEAR(w.scene.clearance({3.6, 0.0}, api::Time()), 0.6, 1e-9);  // the doorway jambs
  RenderOptions ro;
  ro.intrinsics.width = 640;
  ro.intrinsics.height = 480;
  ro.intrinsics.fx = ro.intrinsics.fy = 460.0;
  ro.intrinsics.cx = 320.0;
  ro.intrinsics.cy = 240.0;
  ro.depth_noise = false;
  ro.color_noise_levels = 0.0;
  Renderer renderer(ro);
  constexpr double kPitch = AliasWorldOptions::kRoomPitchM, kTilt = 33.0 * std::numbers::pi / 180.0;
  // The robot's camera (0.55 m high, tilted 33 deg down) at (x, y, yaw) in room `room`'s frame.
  auto render_at = [&](int room, double x, double y, double yaw) {
    return renderer.render(w.scene, api::Time(), robot_camera_pose({room * kPitch + x, y}, yaw, 0.55, kTilt), 7);
  };
  // Views that stay inside one room (towards the side walls and their furniture, into a corner)
  // and views through a doorway into the neighbour: the same pose relative to another room gives
  // the same picture.
  struct View {
    double x, y, yaw;
    int room_a, room_b;
  };
  const double half_pi = std::numbers::pi / 2;
  for (const View& v : {View{1.8, 0.0, half_pi, 0, 1}, View{1.8, 0.0, half_pi, 0, 2}, View{1.0, 0.3, -half_pi, 1, 2},
                        View{0.9, 0.0, 0.7, 0, 1}, View{2.7, -0.2, 3.0, 1, 2}, View{0.9, 0.0, 0.0, 0, 1},
                        View{2.7, 0.0, std::numbers::pi, 1, 2}}) {
    const RenderedFrame a = render_at(v.room_a, v.x, v.y, v.yaw);
    const RenderedFrame b = render_at(v.room_b, v.x, v.y, v.yaw);
    EXPECT_GT(fraction_alike(a, b), 0.995) << "rooms " << v.room_a << " and " << v.room_b << " seen from (" << v.x
                                           << ", " << v.y << ", " << v.yaw << ")";
  }
  // The comparison can tell places apart: 0.3 m further along in the same room, or another
  // world's room, is a different picture.
  const RenderedFrame here = render_at(0, 1.8, 0.0, half_pi);
  EXPECT_LT(fraction_alike(here, render_at(0, 2.1, 0.0, half_pi)), 0.5);
  const World other = make_alias_world(SurfaceStyle::kRegular, 2);
  EXPECT_LT(fraction_alike(here, renderer.render(other.scene, api::Time(), robot_camera_pose({1.8, 0.0}, half_pi, 0.55, kTilt), 7)),
            0.5);
}

TEST(SceneWorldsTest, AliasWorldRejectsASingleRoom) {
  AliasWorldOptions o;
  o.rooms = 1;
  EXPECT_THROW(make_alias_world(SurfaceStyle::kRegular, 1, o), std::invalid_argument);
  o.rooms = 4;
  const World w = make_alias_world(SurfaceStyle::kSparse, 1, o);
  EXPECT_NEAR(w.free_path.back().x(), 4 * AliasWorldOptions::kRoomPitchM - 0.9, 1e-12);
  expect_free(w);
}

TEST(SceneWorldsTest, OutdoorLoopAndRampLaneAreFree) {
  const World w = make_outdoor_world(8);
  expect_free(w);
  int inside = 0;
  EXPECT_GE(min_clearance_along(w.scene, {{24, 4}, {42, 4}}, false, 1.3, &inside), 1.3);
  EXPECT_EQ(inside, 0);
  // The nearest obstacle to the south side's middle is the lamp post at (0, 1), 0.15 m wide.
  EXPECT_NEAR(w.scene.clearance({0, 4}, api::Time()), 3.0 - 0.075, 1e-9);
  // The main building's south face at y = 8.
  EXPECT_NEAR(w.scene.clearance({-17, 6.5}, api::Time()), 1.5, 1e-9);
}

// The points of an open polyline every `step` metres along each segment, plus its end point, each
// with the unit normal (left) of its segment.
std::vector<std::pair<Vector2d, Vector2d>> samples_along(const std::vector<Vector2d>& path,
                                                         double step) {
  std::vector<std::pair<Vector2d, Vector2d>> out;
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const Vector2d a = path[i], b = path[i + 1];
    const double len = (b - a).norm();
    const Vector2d dir = (b - a) / len, n(-dir.y(), dir.x());
    const int count = static_cast<int>(std::ceil(len / step));
    for (int k = 0; k < count; ++k) out.emplace_back(a + dir * (len * k / count), n);
    if (i + 2 == path.size()) out.emplace_back(b, n);
  }
  return out;
}

// The documented height of the outdoor world's terrace route at x (on or beside ramp_path).
double terrace_route_height(double x) {
  if (x <= 28.0) return 0.0;
  if (x >= 58.0) return 3.0;
  return 0.1 * (x - 28.0);
}

TEST(SceneWorldsTest, OutdoorRampRouteKeepsItsClearance) {
  for (std::uint64_t seed : {8u, 3u}) {
    const World w = make_outdoor_world(seed);
    ASSERT_EQ(w.ramp_path.size(), 5u);
    EXPECT_EQ(w.ramp_path[0], Vector2d(24, 32));
    EXPECT_EQ(w.ramp_path[1], Vector2d(24, 34));
    EXPECT_EQ(w.ramp_path[2], Vector2d(28, 34));  // the foot
    EXPECT_EQ(w.ramp_path[3], Vector2d(58, 34));  // the top
    EXPECT_EQ(w.ramp_path[4], Vector2d(62, 34));  // the terrace centre
    EXPECT_DOUBLE_EQ(w.ramp_half_width_m, 1.5);
    // It starts on the loop (its north-east corner), which is still free as documented.
    EXPECT_NE(std::find(w.free_path.begin(), w.free_path.end(), w.ramp_path.front()),
              w.free_path.end());
    expect_free(w);
    int inside = 0;
    EXPECT_GE(min_clearance_along(w.scene, w.ramp_path, false, w.ramp_half_width_m, &inside),
              w.ramp_half_width_m);
    EXPECT_EQ(inside, 0);
    // The robot (disc radius 0.34 m) keeps >= 1.16 m from the parapets all the way.
    EXPECT_GE(w.ramp_half_width_m - 0.34, 1.16);
    // The documented geometry: parapets' inner faces 1.6 m from the axis on the incline and at the
    // ramp's mouth; the parapets themselves are obstacles.
    const api::Time t;
    EXPECT_NEAR(w.scene.clearance({43, 34}, t), 1.6, 1e-9);
    EXPECT_NEAR(w.scene.clearance({58.1, 34}, t), 1.6, 1e-9);
    for (const Vector2d& p : {Vector2d(28.1, 32.3), Vector2d(57.9, 35.7), Vector2d(58.1, 31.0),
                              Vector2d(58.1, 37.0), Vector2d(62, 37.9), Vector2d(65.9, 34)}) {
      EXPECT_EQ(w.scene.clearance(p, t), 0.0) << p.transpose();
    }
  }
}

TEST(SceneWorldsTest, OutdoorRampRisesLinearlyToAFlatTerrace) {
  const World w = make_outdoor_world(8);
  int on_incline = 0, on_terrace = 0;
  for (const auto& [p, n] : samples_along(w.ramp_path, 0.02)) {
    // The centre line and the borders of the free region (across the deck).
    for (double off : {0.0, -w.ramp_half_width_m, w.ramp_half_width_m}) {
      const Vector2d q = p + n * off;
      const std::optional<double> h = w.scene.ground_height(q);
      ASSERT_TRUE(h.has_value()) << q.transpose();
      if (q.x() > 58.0) {
        EXPECT_EQ(*h, 3.0) << q.transpose();
        ++on_terrace;
      } else {
        EXPECT_NEAR(*h, terrace_route_height(q.x()), 1e-9) << q.transpose();
        on_incline += q.x() > 28.0;
      }
    }
  }
  EXPECT_GE(on_incline, 3 * 1499);  // x in (28, 58] every 2 cm
  EXPECT_GT(on_terrace, 3 * 150);
  // Slope at most 10 %: 3 m over 30 m.
  const Scene& sc = w.scene;
  EXPECT_NEAR(sc.ground_height({40.0, 34.0}).value() - sc.ground_height({30.0, 34.0}).value(), 1.0,
              1e-9);
  // The whole terrace top is flat at exactly 3 m.
  for (double x = 58.05; x < 66.0; x += 0.1) {
    for (double y = 30.05; y < 38.0; y += 0.1) {
      ASSERT_EQ(w.scene.ground_height({x, y}).value_or(-1.0), 3.0) << x << " " << y;
    }
  }
  // Off the structure: the pavement.
  EXPECT_EQ(w.scene.ground_height({45.0, 31.0}).value_or(-1.0), 0.0);
  EXPECT_EQ(w.scene.ground_height({67.0, 34.0}).value_or(-1.0), 0.0);
}

TEST(SceneWorldsTest, OutdoorTerraceHasRoomToTurnAroundAndParapetsAllRound) {
  const World w = make_outdoor_world(8);
  const api::Time t;
  const Vector2d c = w.ramp_path.back();
  EXPECT_GE(w.ramp_turnaround_radius_m, 1.2);
  EXPECT_GE(w.scene.clearance(c, t), w.ramp_turnaround_radius_m);
  EXPECT_NEAR(w.scene.clearance(c, t), 3.8, 1e-9);  // the east and north parapets
  EXPECT_FALSE(w.scene.collides(c, 1.2, t));
  // The robot's 0.46 x 0.48 m body turning in place there, every 5 degrees.
  for (int deg = 0; deg < 360; deg += 5) {
    const double a = deg * std::numbers::pi / 180.0;
    const Vector2d ex(std::cos(a), std::sin(a)), ey(-std::sin(a), std::cos(a));
    const std::vector<Vector2d> body = {c - 0.23 * ex - 0.24 * ey, c + 0.23 * ex - 0.24 * ey,
                                        c + 0.23 * ex + 0.24 * ey, c - 0.23 * ex + 0.24 * ey};
    EXPECT_FALSE(w.scene.collides(body, t)) << deg;
  }
  // No way off but down the ramp: from the terrace centre in every direction, a robot disc
  // (radius 0.34 m) meets an obstacle before its centre leaves the raised ground, unless it runs
  // down the ramp to its foot (x = 28).
  int feet = 0;
  for (int k = 0; k < 360; ++k) {
    const double a = k * std::numbers::pi / 180.0;
    const Vector2d d(std::cos(a), std::sin(a));
    bool stopped = false, at_foot = false;
    for (double s = 0.0; s < 80.0 && !stopped && !at_foot; s += 0.02) {
      const Vector2d p = c + d * s;
      at_foot = p.x() <= 28.0;
      stopped = w.scene.clearance(p, t) <= 0.34;
      if (!stopped && !at_foot) {
        ASSERT_GT(w.scene.ground_height(p).value_or(-1.0), 0.0)
            << "heading " << k << " deg, at " << p.transpose();
      }
    }
    EXPECT_TRUE(stopped || at_foot) << k;
    // Only straight down the ramp (within atan(1.26 / 34) of west) reaches the foot.
    if (at_foot) {
      EXPECT_LE(std::abs(k - 180), 2) << k;
    }
    feet += at_foot;
  }
  EXPECT_GE(feet, 1);
}

TEST(SceneWorldsTest, OtherWorldsHaveNoRampRoute) {
  EXPECT_TRUE(make_indoor_world(SurfaceStyle::kRegular, 1).ramp_path.empty());
  const World road = make_road_world(1, {.length_m = 40.0});
  EXPECT_TRUE(road.ramp_path.empty());
  EXPECT_EQ(road.ramp_half_width_m, 0.0);
  const std::vector<Vector2d> path = {{0, 0}, {5, 0}};
  EXPECT_TRUE(make_world_around_path(path, SurfaceStyle::kSparse, 1).ramp_path.empty());
}

TEST(SceneWorldsTest, RoadIsFreeAndSnowIsLowTexture) {
  for (bool snowy : {false, true}) {
    RoadWorldOptions o;
    o.snowy = snowy;
    o.length_m = 80;
    const World w = make_road_world(5, o);
    EXPECT_FALSE(w.free_path_closed);
    expect_free(w);
    EXPECT_NEAR(w.scene.clearance({10, 0}, api::Time()), 3.5, 1e-9);  // the curbs
  }
}

TEST(SceneWorldsTest, WorldAroundAPathKeepsItsClearance) {
  // An S-bend followed by a loop back that passes 3 m from the start: walls must not block the
  // returning leg.
  std::vector<Vector2d> path;
  for (int i = 0; i <= 300; ++i) {
    const double s = i * 0.1;
    path.emplace_back(s, 2.0 * std::sin(s / 5.0));
  }
  for (int i = 0; i <= 200; ++i) {
    const double a = std::numbers::pi * i / 200.0;
    path.emplace_back(30.0 + 4.0 * std::sin(a), 4.0 - 4.0 * std::cos(a) + 2.0 * std::sin(6.0));
  }
  path.emplace_back(5.0, 8.0 + 2.0 * std::sin(6.0));
  for (SurfaceStyle style : {SurfaceStyle::kRegular, SurfaceStyle::kSparse, SurfaceStyle::kOutdoor}) {
    AroundPathOptions o;
    o.clearance_m = 1.0;
    const World w = make_world_around_path(path, style, 9, o);
    int inside = 0;
    const double c = min_clearance_along(w.scene, path, false, 1.0, &inside);
    EXPECT_GE(c, 1.0) << static_cast<int>(style);
    EXPECT_EQ(inside, 0);
    // And it is a corridor, not an empty hall: walls close to most of the path.
    int near = 0, total = 0;
    for (std::size_t i = 0; i < path.size(); i += 10, ++total) {
      near += w.scene.clearance(path[i], api::Time()) < (style == SurfaceStyle::kOutdoor ? 2.6 : 1.8);
    }
    EXPECT_GT(near, total * 3 / 4) << static_cast<int>(style);
  }
  EXPECT_THROW(make_world_around_path(std::vector<Vector2d>{{0, 0}}, SurfaceStyle::kRegular, 1),
               std::invalid_argument);
}

}  // namespace
}  // namespace sim::render
