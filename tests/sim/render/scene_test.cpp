#include "sim/render/scene.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "sim/render/preview.hpp"
#include "sim/render/scene_builder.hpp"
#include "test_support.hpp"

namespace sim::render {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

api::Time at_s(double s) { return api::Time::from_seconds(s); }

TEST(SceneTest, FaceTextureMappingPutsTexelsWhereTheMaterialSays) {
  Scene scene;
  const TextureId tex = testing::solid_texture(scene, {10, 20, 30});  // 4 x 4 texels
  Material tiled{tex, 0.25, Eigen::Vector3f::Ones()};
  const Face f = scene.quad({1, 2, 3}, {2, 0, 0}, {0, 0, -1}, tiled, SurfaceKind::kWall);
  const Vector3d p = Vector3d(1, 2, 3) + Vector3d(0.5, 0, -0.75);
  EXPECT_NEAR(f.tex_s.dot(p - f.tex_origin), 2.0, 1e-12);  // 0.5 m / 0.25 m per texel
  EXPECT_NEAR(f.tex_t.dot(p - f.tex_origin), 3.0, 1e-12);
  Material fit{tex, 0.0, Eigen::Vector3f::Ones()};
  const Face g = scene.quad({0, 0, 0}, {2, 0, 0}, {0.5, 1, 0}, fit, SurfaceKind::kWall);  // skewed
  const Vector3d far_corner = g.vertices[2];
  EXPECT_NEAR(g.tex_s.dot(far_corner - g.tex_origin), 4.0, 1e-12);
  EXPECT_NEAR(g.tex_t.dot(far_corner - g.tex_origin), 4.0, 1e-12);
  EXPECT_NEAR(g.tex_s.dot(g.vertices[3] - g.tex_origin), 0.0, 1e-12);
}

TEST(SceneTest, RejectsUnknownTexturesAndDegenerateFaces) {
  Scene scene;
  Object o;
  Face f;
  f.vertices = {Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(1, 1, 0), Vector3d(0, 1, 0)};
  f.texture = 3;
  o.faces.push_back(f);
  EXPECT_THROW(scene.add_static(o), std::invalid_argument);
  testing::solid_texture(scene, {1, 2, 3});
  o.faces[0].texture = 0;
  o.faces[0].vertices = {Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(2, 0, 0), Vector3d(0, 1, 0)};
  EXPECT_THROW(scene.add_static(o), std::invalid_argument);
}

TEST(SceneTest, DynamicObstaclesFollowTheirMotionAtTwoTimes) {
  SceneBuilder b(SurfaceStyle::kOutdoor, 3);
  // A person walking north at 1.2 m/s from t = 1 s.
  const ObjectId person = b.add_person(Motion::constant_velocity({0, 0}, std::numbers::pi / 2, 1.2, at_s(1.0)));
  // A car accelerating east at 2 m/s^2 up to 10 m/s.
  const ObjectId car = b.add_car(Motion::accelerating({0, 10}, 0.0, 2.0, 10.0, at_s(0.0)));
  // A box appearing at t = 5 s.
  const ObjectId box = b.add_box_obstacle(Motion::appearing({5, 5}, 0.0, at_s(5.0)), {0.5, 0.5, 0.5});
  const Scene scene = b.take();

  EXPECT_NEAR(scene.T_world_object(person, at_s(0.5)).translation().y(), 0.0, 1e-12);
  EXPECT_NEAR(scene.T_world_object(person, at_s(3.0)).translation().y(), 2.4, 1e-9);
  EXPECT_NEAR(scene.T_world_object(person, at_s(3.0)).translation().x(), 0.0, 1e-9);
  EXPECT_NEAR(scene.motion(person)->speed_at(at_s(2.0)), 1.2, 1e-12);

  EXPECT_NEAR(scene.T_world_object(car, at_s(2.0)).translation().x(), 4.0, 1e-9);    // a t^2 / 2
  EXPECT_NEAR(scene.T_world_object(car, at_s(10.0)).translation().x(), 75.0, 1e-9);  // 25 + 10 * 5
  EXPECT_NEAR(scene.motion(car)->speed_at(at_s(10.0)), 10.0, 1e-12);

  EXPECT_FALSE(scene.present(box, at_s(4.99)));
  EXPECT_TRUE(scene.present(box, at_s(5.0)));

  // Footprints move with the objects and appear with them.
  EXPECT_NEAR(scene.clearance({0, 2.4}, at_s(3.0)), 0.0, 1e-12);
  EXPECT_GT(scene.clearance({5, 4.0}, at_s(4.0)), 0.74);  // box absent: nearest is the person
  EXPECT_NEAR(scene.clearance({5, 4.0}, at_s(6.0)), 0.75, 1e-9);
  // Faces are only collected when present.
  std::vector<Face> before, after;
  scene.collect_faces(at_s(4.0), before);
  scene.collect_faces(at_s(6.0), after);
  EXPECT_EQ(after.size(), before.size() + 5);  // a box: 4 sides and a top
}

TEST(SceneTest, ClearanceAndCollisionOnASimpleScene) {
  SceneBuilder b(SurfaceStyle::kRegular, 1);
  const Material m = b.material(Role::kFurniture);
  b.add_box({2, 0}, {1, 1, 0.8}, 0.0, m, m);                 // obstacle [1.5, 2.5] x [-0.5, 0.5]
  b.add_box({-3, 0}, {1, 1, 0.03}, 0.0, m, m, 0.0, "mat");   // 3 cm: no obstacle
  b.add_box({0, -3}, {1, 1, 0.5}, 0.0, m, m, 2.1, "shelf");  // above 2 m: no obstacle
  const Scene scene = b.take();
  const api::Time t;
  EXPECT_NEAR(scene.clearance({0, 0}, t), 1.5, 1e-12);
  EXPECT_NEAR(scene.clearance({2, 0}, t), 0.0, 1e-12);
  EXPECT_NEAR(scene.clearance({3, 1}, t), std::sqrt(0.5), 1e-12);
  EXPECT_TRUE(scene.collides({0, 0}, 1.6, t));
  EXPECT_FALSE(scene.collides({0, 0}, 1.4, t));
  EXPECT_FALSE(scene.collides({-3, 0}, 0.2, t));
  EXPECT_FALSE(scene.collides({0, -3}, 0.2, t));
  const std::vector<Vector2d> robot_far = {{0, -0.2}, {0.4, -0.2}, {0.4, 0.2}, {0, 0.2}};
  const std::vector<Vector2d> robot_touching = {{1.2, -0.2}, {1.6, -0.2}, {1.6, 0.2}, {1.2, 0.2}};
  const std::vector<Vector2d> robot_around = {{1, -1}, {3, -1}, {3, 1}, {1, 1}};  // contains it
  EXPECT_FALSE(scene.collides(robot_far, t));
  EXPECT_TRUE(scene.collides(robot_touching, t));
  EXPECT_TRUE(scene.collides(robot_around, t));
  EXPECT_EQ(scene.footprints_at(t).size(), 1u);
}

TEST(SceneTest, CorridorAndRoomWallsSitWhereTheOptionsSay) {
  SceneBuilder b(SurfaceStyle::kSparse, 6);
  WallOptions w;
  w.openings = {{5.0, 1.0, 2.05}};  // a doorway 4.5..5.5 m along the corridor's walls
  b.add_corridor({0, 0}, {10, 0}, 1.5, w);
  RoomOptions room;
  room.doors = {{RoomDoor::Side::kEast, 23.0, 1.2, 2.05}};
  b.add_room(Eigen::AlignedBox2d(Vector2d(20, 20), Vector2d(24, 26)), room);
  const Scene scene = b.take();
  const api::Time t;
  EXPECT_NEAR(scene.clearance({2, 0}, t), 0.75, 1e-9);   // inner faces at y = +-0.75
  EXPECT_NEAR(scene.clearance({5, 0.8}, t), 0.5, 1e-9);  // in the doorway: jambs at x = 4.5, 5.5
  EXPECT_NEAR(scene.clearance({22, 23}, t), 2.0, 1e-9);  // inner faces on the box
  EXPECT_NEAR(scene.clearance({24.05, 23}, t), 0.6, 1e-9);  // east door, 1.2 m wide at y = 23
  EXPECT_GT(scene.clearance({24.05, 23}, t), 0.0);
}

TEST(SceneTest, GroundHeightFollowsTheRamp) {
  const World w = make_outdoor_world(5);
  const Scene& s = w.scene;
  EXPECT_NEAR(s.ground_height({0, 4}).value(), 0.0, 1e-9);
  EXPECT_NEAR(s.ground_height({31.5, 4}).value(), 0.125, 1e-9);  // half-way up the incline
  EXPECT_NEAR(s.ground_height({34, 4}).value(), 0.25, 1e-9);     // platform
  EXPECT_NEAR(s.ground_height({37, 4}).value(), 0.25 / 3, 1e-9); // coming down
  EXPECT_NEAR(s.ground_height({0, -3}).value(), 0.002, 1e-9);    // road surface
  EXPECT_FALSE(s.ground_height({500, 500}).has_value());
}

TEST(SceneTest, RampedTerraceAtAnyHeadingIsDrivableAndFenced) {
  // A 12 m ramp rising 1.2 m along heading 2 rad from (1, 2), up to a 5 x 6 m terrace shifted
  // 1 m to the left of the ramp's axis; every edge fenced.
  SceneBuilder b(SurfaceStyle::kOutdoor, 3);
  b.add_ground(Eigen::AlignedBox2d(Vector2d(-40, -40), Vector2d(40, 40)), Role::kPavement);
  TerraceOptions o;
  o.ramp_length_m = 12.0;
  o.ramp_width_m = 2.4;
  o.rise_m = 1.2;
  o.terrace_length_m = 5.0;
  o.terrace_width_m = 6.0;
  o.terrace_offset_m = 1.0;
  const double yaw = 2.0;
  const Vector2d start(1, 2), dir(std::cos(yaw), std::sin(yaw)), left(-dir.y(), dir.x());
  b.add_ramped_terrace(start, yaw, o);
  const Scene s = b.take();
  const api::Time t;
  auto at = [&](double u, double v) -> Vector2d { return start + dir * u + left * v; };
  for (double u = 0.01; u < 12.0; u += 0.25) {
    for (double v : {-1.0, 0.0, 1.0}) {
      EXPECT_NEAR(s.ground_height(at(u, v)).value(), 0.1 * u, 1e-9) << u << " " << v;
    }
    EXPECT_NEAR(s.clearance(at(u, 0.0), t), 1.0, 1e-9);  // inner faces at |v| = 1.2 - 0.2
    EXPECT_EQ(s.clearance(at(u, 1.1), t), 0.0);
    EXPECT_EQ(s.clearance(at(u, -1.1), t), 0.0);
  }
  for (double u = 12.1; u < 17.0; u += 0.3) {
    for (double v = -1.9; v < 4.0; v += 0.3) {
      EXPECT_NEAR(s.ground_height(at(u, v)).value(), 1.2, 1e-12);
    }
  }
  // The terrace centre (14.5, 1): 2.3 m to the far parapet's inner face (u = 16.8), 2.8 m to the
  // side parapets' (v = 3.8 and v = -1.8).
  EXPECT_NEAR(s.clearance(at(14.5, 1.0), t), 2.3, 1e-9);
  EXPECT_NEAR(s.clearance(at(14.5, -0.3), t), 1.5, 1e-9);
  // Parapets on every terrace edge: beside the mouth, the far edge, both sides.
  for (const Vector2d& p :
       {at(12.1, -1.5), at(12.1, 3.0), at(16.9, 0.0), at(14.0, 3.9), at(14.0, -1.9)}) {
    EXPECT_EQ(s.clearance(p, t), 0.0) << p.transpose();
  }
  // Its mouth is the ramp's width.
  EXPECT_NEAR(s.clearance(at(12.1, 0.0), t), 1.0, 1e-9);

  SceneBuilder bad(SurfaceStyle::kOutdoor, 3);
  o.ramp_width_m = 6.0;  // wider than the terrace's near edge between its side parapets
  EXPECT_THROW(bad.add_ramped_terrace(start, yaw, o), std::invalid_argument);
  o.ramp_width_m = 2.4;
  o.rise_m = 0.0;
  EXPECT_THROW(bad.add_ramped_terrace(start, yaw, o), std::invalid_argument);
}

TEST(RenderPreviewTest, TopDownMapDrawsFloorAndObstacles) {
  SceneBuilder b(SurfaceStyle::kSparse, 2);
  b.add_ground(Eigen::AlignedBox2d(Vector2d(-2, -2), Vector2d(2, 2)));
  const Material m = b.material(Role::kFurniture);
  b.add_box({1, 1}, {0.6, 0.6, 1}, 0.0, m, m);
  b.add_person(Motion::constant_velocity({-1, -1}, 0.0, 1.0, api::Time::from_seconds(10)));
  const Scene scene = b.take();
  const MapView view = MapView::fit(scene.bounds(), 50.0, 0.5);
  EXPECT_EQ(view.width, 250);
  EXPECT_EQ(view.height, 250);
  const Vector2d px = view.to_pixel({1, 1});
  EXPECT_NEAR(px.x(), 175.0, 1e-9);
  EXPECT_NEAR(px.y(), 75.0, 1e-9);
  EXPECT_LT((view.to_world(px) - Vector2d(1, 1)).norm(), 1e-12);
  const api::Image map = top_down_map(scene, api::Time(), view);
  ASSERT_EQ(map.format, api::PixelFormat::kRgb8);
  auto pixel = [&](const Vector2d& xy) {
    const Vector2d p = view.to_pixel(xy);
    const std::uint8_t* d = map.data->data() + static_cast<std::size_t>(p.y()) * map.step + 3 * static_cast<std::size_t>(p.x());
    return Rgb{d[0], d[1], d[2]};
  };
  EXPECT_EQ(pixel({1, 1}), (Rgb{75, 75, 80}));    // static obstacle
  EXPECT_EQ(pixel({-1, -1}), (Rgb{220, 40, 40})); // the person, waiting to start
  const Rgb floor = pixel({-1, 1});
  EXPECT_GT(floor[0], 100);  // the floor's mean colour, not the background
}

}  // namespace
}  // namespace sim::render
