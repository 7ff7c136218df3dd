// Planes on frames of the simulator's indoor world (sim_render, D435i-like depth noise and
// grazing-angle dropout), seen from the robot's camera mount: 0.55 m above the floor, tilted
// 35 deg down, as in the recorded in_ge_* / in_sp_* scenarios.
#include <gtest/gtest.h>

#include <cmath>

#include "sim/render/renderer.hpp"
#include "sim/render/scene_builder.hpp"
#include "slam/planes/manhattan.hpp"
#include "slam/planes/plane_extractor.hpp"
#include "synthetic_depth.hpp"

namespace slam::planes {
namespace {

constexpr double kDeg = M_PI / 180.0;

struct SimFixture : ::testing::Test {
  static void SetUpTestSuite() {
    world = new sim::render::World(
        sim::render::make_indoor_world(sim::render::SurfaceStyle::kRegular, 1));
  }
  static void TearDownTestSuite() {
    delete world;
    world = nullptr;
  }
  static sim::render::World* world;

  api::CameraIntrinsics K = [] {
    api::CameraIntrinsics k;
    k.fx = k.fy = 615.0;
    return k;
  }();

  api::Image render(const geometry::SE3& T_world_camera, std::uint64_t seed) {
    sim::render::RenderOptions ro;
    ro.intrinsics = K;
    sim::render::Renderer renderer(ro);
    return renderer.render(world->scene, api::Time(), T_world_camera, seed).depth;
  }
};
sim::render::World* SimFixture::world = nullptr;

// The extracted plane closest to the world plane (n_w, d_w), in the world frame.
std::optional<Plane> find_world_plane(const PlaneExtractionResult& r,
                                      const geometry::SE3& T_world_camera,
                                      const Eigen::Vector3d& n_w, double d_w) {
  std::optional<Plane> best;
  double best_cost = 1e9;
  for (const Plane& p : r.planes) {
    Plane w = transform_plane(T_world_camera, p);
    if (w.normal.dot(n_w) < 0.0) {
      w.normal = -w.normal;
      w.d_m = -w.d_m;
    }
    const double cost = std::acos(std::min(1.0, w.normal.dot(n_w))) + std::abs(w.d_m - d_w);
    if (cost < best_cost) {
      best_cost = cost;
      best = w;
    }
  }
  return best;
}

TEST_F(SimFixture, FloorAndWallOfTheIndoorWorld) {
  // From the loop's south leg (y = -2.5), facing the central block's south wall (y = -1.5, 1 m
  // ahead; its door is at x = 0, out of view) and then facing along the loop (+x).
  struct View {
    Eigen::Vector2d xy;
    double yaw;
    bool wall;
  };
  const View views[] = {{{1.5, -2.5}, 90 * kDeg, true},
                        {{-1.5, -2.5}, 90 * kDeg, true},
                        {{0.0, -2.5}, 0.0, false},
                        {{3.5, 0.0}, 90 * kDeg, false}};
  PlaneExtractor ex(PlaneExtractionOptions{}, K);
  std::uint64_t seed = 1;
  for (const View& v : views) {
    SCOPED_TRACE("view at (" + std::to_string(v.xy.x()) + ", " + std::to_string(v.xy.y()) + ")");
    const geometry::SE3 T_wc =
        testing::camera_pose(Eigen::Vector3d(v.xy.x(), v.xy.y(), 0.55), v.yaw, 35 * kDeg);
    const PlaneExtractionResult r = ex.extract(render(T_wc, seed++));
    ASSERT_EQ(r.status, PlaneExtractionStatus::kOk);
    ASSERT_FALSE(r.planes.empty());
    const auto floor = find_world_plane(r, T_wc, Eigen::Vector3d::UnitZ(), 0.0);
    ASSERT_TRUE(floor.has_value());
    EXPECT_LT(std::acos(std::min(1.0, floor->normal.z())), 1.0 * kDeg);
    EXPECT_LT(std::abs(floor->d_m), 0.01);
    if (v.wall) {
      // The wall face y = -1.5 facing -y: n = -y, d = -1.5 in n . p + d = 0 form.
      const auto wall = find_world_plane(r, T_wc, -Eigen::Vector3d::UnitY(), -1.5);
      ASSERT_TRUE(wall.has_value());
      EXPECT_LT(std::acos(std::min(1.0, -wall->normal.y())), 1.0 * kDeg);
      EXPECT_LT(std::abs(wall->d_m + 1.5), 0.01);
      EXPECT_GT(wall->inlier_count, 5000);
      // Floor + wall: a Manhattan frame whose axes are the world's (up to relabelling).
      const auto normals = plane_normal_directions(r.planes);
      ManhattanOptions mo;
      mo.min_axis_support = 1;
      const auto mf = estimate_manhattan_frame({}, normals, mo);
      ASSERT_TRUE(mf.has_value());
      const Eigen::Matrix3d R_wm = T_wc.rotation() * mf->R_camera_manhattan;
      EXPECT_LT(rotation_angle_rad(closest_axis_relabelling(R_wm, Eigen::Matrix3d::Identity()),
                                   Eigen::Matrix3d::Identity()),
                1.0 * kDeg);
    }
  }
}

}  // namespace
}  // namespace slam::planes
