#include <gtest/gtest.h>

#include <cmath>

#include "nav/occupancy_grid.hpp"
#include "synthetic_depth.hpp"

namespace nav {
namespace {

using testing::Box;

GridOptions small_grid() {
  GridOptions o;
  o.origin_xy_m = {-5.0, -5.0};
  o.width_cells = 200;
  o.height_cells = 200;
  o.pixel_stride = 1;
  return o;
}

void integrate(OccupancyGrid& grid, const std::vector<Box>& boxes, int frames, double t0 = 1.0,
               const Eigen::Isometry3d& T = testing::camera_pose(0, 0, 0)) {
  const auto K = testing::small_camera();
  const api::Image depth = testing::render_depth(K, T, boxes);
  for (int i = 0; i < frames; ++i) {
    const auto s = grid.integrate_depth(api::Time::from_seconds(t0 + 0.1 * i), depth, K, T);
    ASSERT_FALSE(s.rejected) << s.reason;
  }
}

TEST(OccupancyGrid, BoxInFrontMarksItsFaceOccupiedAndTheFloorBeforeItFree) {
  OccupancyGrid grid(small_grid());
  const Box box{{2.0, -0.3, 0.0}, {2.4, 0.3, 0.5}};
  integrate(grid, {box}, 3);
  // The front face (x = 2.0) is occupied across the box's width.
  for (double y = -0.25; y <= 0.25; y += 0.05) {
    EXPECT_TRUE(grid.occupied(grid.cell_of({2.01, y}))) << "y " << y;
  }
  // Free in front of it, and beside it.
  for (double x = 1.0; x <= 1.85; x += 0.05) {
    const Cell c = grid.cell_of({x, 0.0});
    EXPECT_LT(grid.log_odds(c), 0.0f) << "x " << x;
    EXPECT_FALSE(grid.occupied(c));
  }
  EXPECT_LT(grid.log_odds(grid.cell_of({2.2, 0.9})), 0.0f);
  // Behind it the floor is hidden (the rays over its top reach the floor beyond the range).
  EXPECT_FALSE(grid.known(grid.cell_of({3.0, 0.0})));
  // Nothing is occupied away from the box.
  int occupied_elsewhere = 0;
  for (int y = 0; y < grid.height(); ++y) {
    for (int x = 0; x < grid.width(); ++x) {
      const Eigen::Vector2d p = grid.centre_of({x, y});
      const bool near_box = p.x() > 1.9 && p.x() < 2.5 && std::abs(p.y()) < 0.4;
      if (!near_box && grid.occupied({x, y})) ++occupied_elsewhere;
    }
  }
  EXPECT_EQ(occupied_elsewhere, 0);

  const GridSnapshot s = grid.snapshot(true);
  ASSERT_GT(s.width, 0);
  auto at = [&](double x, double y) {
    const int ix = static_cast<int>(std::floor((x - s.origin_x_m) / s.resolution_m));
    const int iy = static_cast<int>(std::floor((y - s.origin_y_m) / s.resolution_m));
    return s.cells[static_cast<std::size_t>(iy * s.width + ix)];
  };
  EXPECT_GT(at(2.01, 0.0), 50);
  EXPECT_GE(at(1.5, 0.0), 0);
  EXPECT_LT(at(1.5, 0.0), 50);
  EXPECT_EQ(at(3.0, 0.0), -1);
  EXPECT_EQ(s.version, grid.version());
}

TEST(OccupancyGrid, MovedObstacleIsClearedAndTheNewPlaceMarked) {
  OccupancyGrid grid(small_grid());
  const Box a{{2.0, -0.3, 0.0}, {2.4, 0.3, 0.5}};
  const Box b{{2.0, 0.6, 0.0}, {2.4, 1.0, 0.5}};  // still in view (22 deg off axis)
  integrate(grid, {a}, 5, 1.0);
  ASSERT_TRUE(grid.occupied(grid.cell_of({2.01, 0.0})));
  integrate(grid, {b}, 20, 1.5);
  EXPECT_FALSE(grid.occupied(grid.cell_of({2.01, 0.0})));
  EXPECT_FALSE(grid.occupied(grid.cell_of({2.01, 0.2})));
  EXPECT_TRUE(grid.occupied(grid.cell_of({2.01, 0.8})));
}

TEST(OccupancyGrid, UnobservedCellsInViewDecayOutOfViewOnesAreKept) {
  OccupancyGrid grid(small_grid());
  // A wall hides the cell at (4, 0) from every ray; (-2, 0) is behind the camera.
  const Box wall{{3.0, -3.0, 0.0}, {3.2, 3.0, 2.0}};
  const Cell hidden = grid.cell_of({4.0, 0.0}), behind = grid.cell_of({-2.0, 0.0});
  grid.set_log_odds(hidden, 3.5f);
  grid.set_log_odds(behind, 3.5f);
  integrate(grid, {wall}, 30, 1.0);  // 3 s at 10 Hz, tau 1 s
  EXPECT_FALSE(grid.occupied(hidden));
  EXPECT_LT(std::abs(grid.log_odds(hidden)), 0.3f);
  EXPECT_TRUE(grid.occupied(behind));
  EXPECT_FLOAT_EQ(grid.log_odds(behind), 3.5f);
}

TEST(OccupancyGrid, WhatWalkedOntoFreeFloorFadesOutOfViewStaticObstaclesStay) {
  const Box a{{2.0, -0.3, 0.0}, {2.4, 0.3, 0.5}};   // stands there from the start
  const Box b{{2.0, 0.6, 0.0}, {2.4, 1.0, 0.5}};    // appears on floor seen free
  OccupancyGrid grid(small_grid());
  integrate(grid, {a}, 10, 1.0);
  integrate(grid, {a, b}, 5, 2.0);
  const Cell ca = grid.cell_of({2.01, 0.0}), cb = grid.cell_of({2.01, 0.8});
  ASSERT_TRUE(grid.occupied(ca));
  ASSERT_TRUE(grid.occupied(cb));
  EXPECT_FALSE(grid.transient(ca));
  EXPECT_TRUE(grid.transient(cb));
  // Looking the other way for 2 s: the appeared one fades, the standing one is remembered.
  integrate(grid, {a, b}, 20, 2.5, testing::camera_pose(0, 0, M_PI));
  EXPECT_FALSE(grid.occupied(cb));
  EXPECT_TRUE(grid.occupied(ca));
}

TEST(OccupancyGrid, ALoopCorrectionMovesWhatWasMappedWithTheWorld) {
  // A box mapped from the origin, then the world re-expressed: turned 0.1 rad about z and
  // shifted (0.3, -0.2) m. Its face is where the same motion takes it, nothing is left at the
  // old place (the correction moves, it does not copy), and what was free stays free.
  OccupancyGrid grid(small_grid());
  integrate(grid, {Box{{2.0, -0.3, 0.0}, {2.4, 0.3, 0.5}}}, 3);
  Eigen::Isometry2d T = Eigen::Isometry2d::Identity();
  T.linear() = Eigen::Rotation2Dd(0.1).toRotationMatrix();
  T.translation() = Eigen::Vector2d(0.3, -0.2);
  const Cell face = grid.cell_of({2.01, 0.0});
  ASSERT_TRUE(grid.occupied(face));
  const float face_value = grid.log_odds(face);
  const Eigen::Vector2d free_xy(1.2, 0.0);
  ASSERT_LT(grid.log_odds(grid.cell_of(free_xy)), 0.0f);
  const std::uint64_t version = grid.version();

  ASSERT_TRUE(grid.transform(T));
  EXPECT_GT(grid.version(), version);  // the dashboard's map is sent again
  int occupied_on_moved_face = 0, occupied_on_old_face = 0;
  for (double y = -0.25; y <= 0.25; y += 0.05) {
    occupied_on_moved_face += grid.occupied(grid.cell_of(T * Eigen::Vector2d(2.01, y)));
    occupied_on_old_face += grid.occupied(grid.cell_of({2.01, y}));
  }
  EXPECT_GE(occupied_on_moved_face, 10);  // of 11 (nearest-cell resampling may miss one)
  EXPECT_EQ(occupied_on_old_face, 0);
  EXPECT_FLOAT_EQ(grid.log_odds(grid.cell_of(T * grid.centre_of(face))), face_value);
  EXPECT_LT(grid.log_odds(grid.cell_of(T * free_xy)), 0.0f);
  // The snapshot's known area moved with it.
  const auto box = grid.known_bounds();
  ASSERT_TRUE(box.has_value());
  EXPECT_TRUE(box->contains(Eigen::Vector2i(grid.cell_of(T * Eigen::Vector2d(2.01, 0.0)).x,
                                            grid.cell_of(T * Eigen::Vector2d(2.01, 0.0)).y)));
}

TEST(OccupancyGrid, ACorrectionOffTheGridDropsWhatLeavesItAndANonFiniteOneIsIgnored) {
  OccupancyGrid grid(small_grid());  // x, y in [-5, 5)
  integrate(grid, {Box{{2.0, -0.3, 0.0}, {2.4, 0.3, 0.5}}}, 3);
  const Cell face = grid.cell_of({2.01, 0.0});
  Eigen::Isometry2d bad = Eigen::Isometry2d::Identity();
  bad.translation().x() = std::nan("");
  EXPECT_FALSE(grid.transform(bad));
  EXPECT_TRUE(grid.occupied(face));  // unchanged
  Eigen::Isometry2d far = Eigen::Isometry2d::Identity();
  far.translation() = Eigen::Vector2d(20.0, 0.0);  // everything lands beyond x = 5
  ASSERT_TRUE(grid.transform(far));
  EXPECT_FALSE(grid.known_bounds().has_value());
  EXPECT_FALSE(grid.occupied(face));
}

TEST(OccupancyGrid, BadFramesAreRejectedAndChangeNothing) {
  OccupancyGrid grid(small_grid());
  const auto K = testing::small_camera();
  const auto T = testing::camera_pose(0, 0, 0);
  api::Image depth = testing::render_depth(K, T, {});
  api::CameraIntrinsics wrong = K;
  wrong.width = 100;
  EXPECT_TRUE(grid.integrate_depth(api::Time::from_seconds(1), depth, wrong, T).rejected);
  Eigen::Isometry3d bad = T;
  bad.translation().x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(grid.integrate_depth(api::Time::from_seconds(1), depth, K, bad).rejected);
  api::Image mono = depth;
  mono.format = api::PixelFormat::kMono8;
  EXPECT_TRUE(grid.integrate_depth(api::Time::from_seconds(1), mono, K, T).rejected);
  EXPECT_TRUE(grid.integrate_depth(api::Time::from_seconds(1), api::Image{}, K, T).rejected);
  EXPECT_EQ(grid.version(), 0u);
  EXPECT_FALSE(grid.known_bounds().has_value());
}

}  // namespace
}  // namespace nav
