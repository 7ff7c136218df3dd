#include <gtest/gtest.h>

#include "nav/obstacle_tracker.hpp"
#include "synthetic_depth.hpp"

namespace nav {
namespace {

using testing::Box;

// A box walking across the view at 1 m/s over floor seen free before, beside a box that stands
// still and a long wall: only the walker is a moving track, with about its velocity.
TEST(ObstacleTracker, TracksWhatMovesOverFreeFloorAndNothingElse) {
  GridOptions go;
  go.origin_xy_m = {-5.0, -5.0};
  go.width_cells = 200;
  go.height_cells = 200;
  go.pixel_stride = 1;
  OccupancyGrid grid(go);
  ObstacleTracker tracker(TrackerOptions{});
  const auto K = testing::small_camera();
  const auto T = testing::camera_pose(0, 0, 0);
  const Box standing{{2.5, 0.8, 0.0}, {2.8, 1.1, 0.6}};
  const Box wall{{4.6, -4.0, 0.0}, {4.8, 4.0, 1.0}};
  auto walker = [](double t) {
    const double y = -1.0 + 1.0 * t;
    return Box{{2.8, y - 0.15, 0.0}, {3.1, y + 0.15, 1.0}};
  };
  double t = 0.0;
  for (int i = 0; i < 10; ++i, t += 0.1) {  // the floor without the walker
    grid.integrate_depth(api::Time::from_seconds(1.0 + t), testing::render_depth(K, T, {standing, wall}), K, T);
    tracker.update(api::Time::from_seconds(1.0 + t), grid, {0.0, 0.0});
  }
  const double t_walk = t;
  for (int i = 0; i < 12; ++i, t += 0.1) {
    grid.integrate_depth(api::Time::from_seconds(1.0 + t),
                         testing::render_depth(K, T, {standing, wall, walker(t - t_walk)}), K, T);
    tracker.update(api::Time::from_seconds(1.0 + t), grid, {0.0, 0.0});
  }
  const api::Time now = api::Time::from_seconds(1.0 + t - 0.1);
  const auto moving = tracker.moving(now);
  ASSERT_EQ(moving.size(), 1u);
  const Box w = walker(t - 0.1 - t_walk);
  EXPECT_NEAR(moving[0].position_m.y(), 0.5 * (w.min.y() + w.max.y()), 0.25);
  EXPECT_NEAR(moving[0].position_m.x(), 2.85, 0.2);  // its visible front face
  EXPECT_NEAR(moving[0].velocity_mps.y(), 1.0, 0.3);
  EXPECT_NEAR(moving[0].velocity_mps.x(), 0.0, 0.3);
  // The standing box is tracked, but not moving; pieces of the wall (the walker and the box
  // occlude parts of it, so they are shorter than the structure limit) are not moving either.
  bool standing_seen = false;
  for (const auto& tr : tracker.tracks()) {
    if (std::abs(tr.position_m.y() - 0.95) < 0.3 && std::abs(tr.position_m.x() - 2.55) < 0.3) {
      standing_seen = true;
      EXPECT_FALSE(tr.moving);
    }
    if (tr.position_m.x() > 4.4) {
      EXPECT_FALSE(tr.moving) << "the wall moves";
    }
  }
  EXPECT_TRUE(standing_seen);
}

}  // namespace
}  // namespace nav
