#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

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
