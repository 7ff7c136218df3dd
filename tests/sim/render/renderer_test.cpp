#include "sim/render/renderer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "sim/render/rng.hpp"
#include "sim/render/scene_builder.hpp"
#include "test_support.hpp"

namespace sim::render {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using slam::geometry::SE3;
using testing::add_quad;
using testing::depth_m;
using testing::ray_cast;
using testing::solid_texture;

constexpr double kPi = std::numbers::pi;
constexpr double kQuantum = 1.0 / 5000.0;

RenderOptions ideal_options() {
  RenderOptions o;
  o.depth_noise = false;
  o.color_noise_levels = 0.0;
  o.output_labels = true;
  return o;
}

// Every pixel of the frame against the reference ray caster: same object; depth equal to the
// analytic plane depth within half a quantum where the depth model gives depth, 0 where it must
// not (range, grazing angle). Pixels whose ray passes within `edge_tol_px` of a face edge may
// differ in the object they see. Returns the number of pixels with valid depth.
int expect_matches_ray_caster(const Scene& scene, api::Time t, const SE3& T_world_camera,
                              const RenderOptions& o, const RenderedFrame& f) {
  const auto& k = o.intrinsics;
  int valid = 0, label_mismatch = 0, errors = 0;
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const auto hit = ray_cast(scene, t, T_world_camera, k, u, v, o.near_clip_m);
      const ObjectId label = f.labels[static_cast<std::size_t>(v) * k.width + u];
      const double d = depth_m(f.depth, u, v);
      if (!hit) {
        if (label != kNoObject) ++label_mismatch;
        if (d != 0.0 && errors++ < 5) ADD_FAILURE() << "depth where nothing is seen at " << u << "," << v;
        continue;
      }
      if (label != hit->object) {
        ++label_mismatch;
        continue;
      }
      const bool in_range = hit->z >= o.min_depth_m && hit->z <= o.max_depth_m;
      const bool grazing = hit->incidence_deg > o.grazing_limit_deg;
      if (in_range && !grazing) {
        ++valid;
        if (std::abs(d - hit->z) > 0.5 * kQuantum + 1e-6 && errors++ < 5) {
          ADD_FAILURE() << "depth " << d << " vs analytic " << hit->z << " at " << u << "," << v;
        }
      } else if (std::abs(hit->z - o.min_depth_m) > 1e-4 && std::abs(hit->z - o.max_depth_m) > 1e-4 &&
                 std::abs(hit->incidence_deg - o.grazing_limit_deg) > 0.01) {
        if (d != 0.0 && errors++ < 5) {
          ADD_FAILURE() << "depth " << d << " should be 0 (z " << hit->z << ", incidence "
                        << hit->incidence_deg << ") at " << u << "," << v;
        }
      }
    }
  }
  // Only pixels whose centre lies on a face edge (to rounding) may disagree.
  EXPECT_LE(label_mismatch, k.width * k.height / 2000) << "label mismatches";
  EXPECT_EQ(errors, 0);
  return valid;
}

TEST(RenderDepthTest, WallAtKnownDistanceAndAngleMatchesAnalyticDepth) {
  Scene scene;
  const TextureId tex = solid_texture(scene, {180, 170, 160});
  add_quad(scene, {3, -20, 10}, {0, 40, 0}, {0, 0, -20}, tex);  // the plane x = 3
  const RenderOptions o = ideal_options();
  Renderer renderer(o);
  for (double yaw_deg : {0.0, 30.0, 55.0}) {
    const double yaw = yaw_deg * kPi / 180.0;
    const SE3 T = look_at({0, 0, 1}, {std::cos(yaw), std::sin(yaw), 1});
    const RenderedFrame f = renderer.render(scene, api::Time(), T, 1);
    const int valid = expect_matches_ray_caster(scene, api::Time(), T, o, f);
    EXPECT_GT(valid, yaw_deg < 40 ? 300000 : 150000) << yaw_deg;
    // Through the principal point (319.5, 239.5) the wall is 3 / cos(yaw) away; pixel (320, 240)
    // looks half a pixel to the right and down of it.
    const Vector3d ray = T.rotation() * Vector3d(0.5 / 525.0, 0.5 / 525.0, 1.0);
    EXPECT_NEAR(depth_m(f.depth, 320, 240), 3.0 / ray.x(), 0.5 * kQuantum + 1e-9) << yaw_deg;
    EXPECT_NEAR(3.0 / ray.x(), 3.0 / std::cos(yaw), 0.01);
  }
}

TEST(RenderDepthTest, FloorSeenByATiltedCameraMatchesAnalyticDepth) {
  Scene scene;
  const TextureId tex = solid_texture(scene, {120, 120, 120});
  const ObjectId floor = add_quad(scene, {-50, -50, 0}, {100, 0, 0}, {0, 100, 0}, tex, SurfaceKind::kGround);
  const RenderOptions o = ideal_options();
  Renderer renderer(o);
  const SE3 T = robot_camera_pose({0.2, -0.1}, 0.3, 0.35, 20.0 * kPi / 180.0);
  const RenderedFrame f = renderer.render(scene, api::Time(), T, 1);
  const int valid = expect_matches_ray_caster(scene, api::Time(), T, o, f);
  EXPECT_GT(valid, 50000);
  // Bottom row centre: analytic depth of the ground plane, and the floor is what it sees.
  EXPECT_EQ(f.labels[479 * 640 + 320], floor);
  // Above the horizon: sky, no depth.
  EXPECT_EQ(f.labels[320], kNoObject);
  EXPECT_EQ(depth_m(f.depth, 320, 0), 0.0);
}

TEST(RenderTest, QuadCrossingBehindTheCameraIsClippedWithoutArtefacts) {
  Scene scene;
  const TextureId a = solid_texture(scene, {200, 50, 50});
  const TextureId b = solid_texture(scene, {50, 200, 50});
  // A floor and a side wall both extending far behind the camera, and one wall the camera sits
  // almost inside of (0.1 m to its left, beyond the near plane for part of it).
  add_quad(scene, {-20, -20, 0}, {40, 0, 0}, {0, 40, 0}, a, SurfaceKind::kGround);
  add_quad(scene, {-20, 0.1, 3}, {40, 0, 0}, {0, 0, -3}, b);
  const RenderOptions o = ideal_options();
  Renderer renderer(o);
  for (double yaw_deg : {0.0, 40.0, 80.0, 100.0}) {
    const SE3 T = robot_camera_pose({0, 0}, yaw_deg * kPi / 180.0, 0.4, 25.0 * kPi / 180.0);
    const RenderedFrame f = renderer.render(scene, api::Time(), T, 1);
    expect_matches_ray_caster(scene, api::Time(), T, o, f);
  }
}

TEST(RenderTest, BoxInFrontOfAWallWinsTheDepthTest) {
  SceneBuilder b(SurfaceStyle::kRegular, 4);
  const Material m = b.material(Role::kWall);
  const Material wood = b.material(Role::kFurniture);
  const ObjectId wall = b.add_box({4.05, 0}, {0.1, 10, 3}, 0.0, m, m, 0.0, "wall");  // face x = 4
  const ObjectId box = b.add_box({2, 0}, {0.5, 0.5, 1.0}, 0.0, wood, wood, 0.0, "box");
  const Scene scene = b.take();
  const RenderOptions o = ideal_options();
  Renderer renderer(o);
  const SE3 T = look_at({0, 0, 0.5}, {4, 0, 0.5});
  const RenderedFrame f = renderer.render(scene, api::Time(), T, 1);
  EXPECT_EQ(f.labels[240 * 640 + 320], box);
  EXPECT_NEAR(depth_m(f.depth, 320, 240), 1.75, 0.5 * kQuantum + 1e-9);
  EXPECT_EQ(f.labels[240 * 640 + 5], wall);
  EXPECT_NEAR(depth_m(f.depth, 5, 240), 4.0, 0.5 * kQuantum + 1e-9);
  expect_matches_ray_caster(scene, api::Time(), T, o, f);
  // Drawing order does not matter: the box added first gives the same picture.
  SceneBuilder b2(SurfaceStyle::kRegular, 4);
  const Material m2 = b2.material(Role::kWall);
  const Material wood2 = b2.material(Role::kFurniture);
  b2.add_box({2, 0}, {0.5, 0.5, 1.0}, 0.0, wood2, wood2, 0.0, "box");
  b2.add_box({4.05, 0}, {0.1, 10, 3}, 0.0, m2, m2, 0.0, "wall");
  const RenderedFrame f2 = renderer.render(b2.take(), api::Time(), T, 1);
  EXPECT_EQ(*f.depth.data, *f2.depth.data);
}

TEST(RenderDepthTest, OutOfRangeAndGrazingPixelsHaveNoDepth) {
  Scene scene;
  const TextureId tex = solid_texture(scene, {150, 150, 150});
  const ObjectId far_wall = add_quad(scene, {10, -50, 20}, {0, 100, 0}, {0, 0, -40}, tex);
  RenderOptions o = ideal_options();
  Renderer renderer(o);
  auto count_depth = [](const RenderedFrame& f) {
    int n = 0;
    for (int v = 0; v < f.depth.height; ++v)
      for (int u = 0; u < f.depth.width; ++u) n += depth_m(f.depth, u, v) > 0.0;
    return n;
  };
  // 10 m away: colour but no depth.
  RenderedFrame f = renderer.render(scene, api::Time(), look_at({0, 0, 1}, {10, 0, 1}), 1);
  EXPECT_EQ(count_depth(f), 0);
  EXPECT_EQ(f.labels[240 * 640 + 320], far_wall);
  // 0.15 m away: closer than min_depth.
  f = renderer.render(scene, api::Time(), look_at({9.85, 0, 1}, {10, 0, 1}), 1);
  EXPECT_EQ(count_depth(f), 0);
  // 0.4 m from the wall, the view at 81-87 degrees from its normal (camera yawed 84 deg, narrow
  // view; everything within 8 m): grazing -> no depth.
  RenderOptions narrow = o;
  narrow.intrinsics = {64, 48, 600.0, 600.0, 31.5, 23.5, {}};
  Renderer narrow_renderer(narrow);
  const double yaw = 84.0 * kPi / 180.0;
  f = narrow_renderer.render(scene, api::Time(), look_at({9.6, 0, 1}, {9.6 + std::cos(yaw), std::sin(yaw), 1}), 1);
  int seen = 0;
  for (ObjectId l : f.labels) seen += l == far_wall;
  EXPECT_GT(seen, 1000);
  EXPECT_EQ(count_depth(f), 0);
  // The same view with a 89 deg limit has depth.
  narrow.grazing_limit_deg = 89.0;
  Renderer lenient(narrow);
  f = lenient.render(scene, api::Time(), look_at({9.6, 0, 1}, {9.6 + std::cos(yaw), std::sin(yaw), 1}), 1);
  EXPECT_GT(count_depth(f), 1000);
}

TEST(RenderDepthTest, NoiseMatchesTheModelSigma) {
  Scene scene;
  const TextureId tex = solid_texture(scene, {150, 150, 150});
  add_quad(scene, {0, -50, 50}, {0, 100, 0}, {0, 0, -100}, tex);  // plane x = 0
  RenderOptions o;
  o.color_noise_levels = 0.0;
  Renderer renderer(o);
  for (double dist : {1.0, 3.0, 6.0}) {
    // Looking straight at the wall: camera z is `dist` at every pixel.
    const SE3 T = look_at({-dist, 0, 1}, {0, 0, 1});
    const RenderedFrame f = renderer.render(scene, api::Time(), T, frame_seed(9, 1));
    double sum = 0.0, sum2 = 0.0;
    int n = 0;
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u) {
        const double d = depth_m(f.depth, u, v);
        if (d == 0.0) continue;
        sum += d - dist;
        sum2 += (d - dist) * (d - dist);
        ++n;
      }
    ASSERT_EQ(n, 640 * 480);
    const double mean = sum / n;
    const double sd = std::sqrt(sum2 / n - mean * mean);
    const double sigma = o.noise.sigma(dist);
    // Standard error of a standard deviation estimate: sigma / sqrt(2 n) (0.13 % here);
    // the tolerance also covers quantization (1/5000 m / sqrt(12)) and the truncated tails.
    const double q_var = kQuantum * kQuantum / 12.0;
    EXPECT_NEAR(sd, std::sqrt(sigma * sigma + q_var), 0.02 * sigma + 6 * sigma / std::sqrt(2.0 * n)) << dist;
    EXPECT_NEAR(mean, 0.0, 6 * sigma / std::sqrt(n) + 0.5 * kQuantum) << dist;
  }
  // Same seed: same noise; another seed: different noise.
  const SE3 T = look_at({-2, 0, 1}, {0, 0, 1});
  const RenderedFrame a = renderer.render(scene, api::Time(), T, 5);
  const RenderedFrame b = renderer.render(scene, api::Time(), T, 5);
  const RenderedFrame c = renderer.render(scene, api::Time(), T, 6);
  EXPECT_EQ(*a.depth.data, *b.depth.data);
  EXPECT_NE(*a.depth.data, *c.depth.data);
}

TEST(RenderTest, SeededRunsAreDeterministic) {
  const World w1 = make_indoor_world(SurfaceStyle::kRegular, 42);
  const World w2 = make_indoor_world(SurfaceStyle::kRegular, 42);
  const World w3 = make_indoor_world(SurfaceStyle::kRegular, 43);
  ASSERT_EQ(w1.scene.static_face_count(), w2.scene.static_face_count());
  Renderer r1{RenderOptions{}};
  Renderer r2{RenderOptions{}};
  const SE3 T = robot_camera_pose(w1.start_xy, w1.start_yaw_rad + 0.4, 0.3, 0.25);
  for (std::uint64_t frame = 0; frame < 3; ++frame) {
    const RenderedFrame a = r1.render(w1.scene, api::Time(), T, frame_seed(7, frame));
    const RenderedFrame b = r2.render(w2.scene, api::Time(), T, frame_seed(7, frame));
    EXPECT_EQ(*a.color.data, *b.color.data);
    EXPECT_EQ(*a.depth.data, *b.depth.data);
  }
  // Another scene seed: other textures and furniture.
  const RenderedFrame a = r1.render(w1.scene, api::Time(), T, frame_seed(7, 0));
  const RenderedFrame c = r1.render(w3.scene, api::Time(), T, frame_seed(7, 0));
  int differ = 0;
  for (std::size_t i = 0; i < a.color.data->size(); ++i) differ += std::abs((*a.color.data)[i] - (*c.color.data)[i]) > 12;
  EXPECT_GT(differ, static_cast<int>(a.color.data->size() / 4));
  // Another noise seed: the same scene, other noise only.
  const RenderedFrame d = r1.render(w1.scene, api::Time(), T, frame_seed(7, 1));
  int big = 0;
  for (std::size_t i = 0; i < a.color.data->size(); ++i) big += std::abs((*a.color.data)[i] - (*d.color.data)[i]) > 12;
  EXPECT_NE(*a.color.data, *d.color.data);
  EXPECT_LT(big, static_cast<int>(a.color.data->size() / 1000));
}

// Corners with a strong minimum eigenvalue of the structure tensor (Shi-Tomasi), counted after
// 5 x 5 non-maximum suppression.
// Threshold on the smaller eigenvalue (OpenCV's normalization: intensities in [0, 1]); at 0.004
// a regular-style frame has ~200 corners, about a fifth of its FAST-20 count.
constexpr float kCornerThreshold = 0.004f;
int strong_corners(const api::Image& color) {
  cv::Mat rgb(color.height, color.width, CV_8UC3, const_cast<std::uint8_t*>(color.data->data()), color.step);
  cv::Mat grey, eig, dilated;
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  cv::cornerMinEigenVal(grey, eig, 3, 3);
  cv::dilate(eig, dilated, cv::Mat::ones(5, 5, CV_8U));
  int n = 0;
  for (int v = 4; v < eig.rows - 4; ++v)
    for (int u = 4; u < eig.cols - 4; ++u) {
      const float e = eig.at<float>(v, u);
      n += e > kCornerThreshold && e >= dilated.at<float>(v, u);
    }
  return n;
}

TEST(RenderTest, SparseStyleHasFarFewerCornersThanRegular) {
  const World regular = make_indoor_world(SurfaceStyle::kRegular, 11);
  const World sparse = make_indoor_world(SurfaceStyle::kSparse, 11);
  Renderer renderer{RenderOptions{}};
  int n_regular = 0, n_sparse = 0;
  // Eight poses around the loop, camera 0.3 m high, tilted 15 degrees down.
  for (int k = 0; k < 8; ++k) {
    const double s = k / 8.0;
    const Vector2d corners[] = {{-3.5, -2.5}, {3.5, -2.5}, {3.5, 2.5}, {-3.5, 2.5}};
    const int side = static_cast<int>(s * 4);
    const Vector2d a = corners[side], b = corners[(side + 1) % 4];
    const double f = s * 4 - side + 0.25;
    const Vector2d xy = a + (b - a) * f;
    const double yaw = std::atan2((b - a).y(), (b - a).x());
    const SE3 T = robot_camera_pose(xy, yaw, 0.3, 15.0 * kPi / 180.0);
    n_regular += strong_corners(renderer.render(regular.scene, api::Time(), T, frame_seed(1, k)).color);
    n_sparse += strong_corners(renderer.render(sparse.scene, api::Time(), T, frame_seed(1, k)).color);
  }
  RecordProperty("regular_corners", n_regular);
  RecordProperty("sparse_corners", n_sparse);
  EXPECT_GT(n_regular, 8 * 150);
  EXPECT_LT(n_sparse, 0.3 * n_regular) << "regular " << n_regular << ", sparse " << n_sparse;
}

TEST(RenderTest, EnclosedIndoorWorldShowsNoCracks) {
  // Inside the closed indoor world every pixel must see a face: a background pixel would be a
  // crack between adjacent faces (or a missing face). Around the loop and looking about.
  for (SurfaceStyle style : {SurfaceStyle::kRegular, SurfaceStyle::kSparse}) {
    const World w = make_indoor_world(style, 5);
    RenderOptions o = ideal_options();
    Renderer renderer(o);
    int holes = 0;
    for (int k = 0; k < 24; ++k) {
      const double s = k / 24.0 * 24.0;  // arc length along the 24 m loop
      const Vector2d corners[] = {{-3.5, -2.5}, {3.5, -2.5}, {3.5, 2.5}, {-3.5, 2.5}};
      const double lengths[] = {7, 5, 7, 5};
      double rest = s;
      int side = 0;
      while (rest > lengths[side]) rest -= lengths[side++];
      const Vector2d a = corners[side], b = corners[(side + 1) % 4];
      const Vector2d xy = a + (b - a) * (rest / lengths[side]);
      const double yaw = std::atan2((b - a).y(), (b - a).x()) + (k % 3 - 1) * 0.6;
      const SE3 T = robot_camera_pose(xy, yaw, 0.3 + 0.2 * (k % 2), (k % 4) * 0.15);
      const RenderedFrame f = renderer.render(w.scene, api::Time(), T, 1);
      for (ObjectId l : f.labels) holes += l == kNoObject;
    }
    EXPECT_EQ(holes, 0) << static_cast<int>(style);
  }
}

TEST(RenderTest, OutdoorTerraceRampShowsNoCracksFromTheRobotCamera) {
  // The robot camera (0.55 m above the deck, 33 deg down relative to the robot, which pitches
  // with the ramp) up and down the terrace route: every ray points below the horizon, so every
  // pixel must see a face; the parapets must be in view.
  const World w = make_outdoor_world(4);
  RenderOptions o = ideal_options();
  Renderer renderer(o);
  const double slope = std::atan(0.1);
  int holes = 0, frames = 0;
  std::size_t parapet_pixels = 0;
  std::vector<bool> is_parapet(w.scene.object_count());
  for (ObjectId id = 0; id < w.scene.object_count(); ++id) {
    is_parapet[id] = w.scene.object(id).name == "parapet";
  }
  for (double x = 24.0; x <= 62.0; x += 1.0) {
    for (double dir : {0.0, kPi}) {
      for (double dyaw : {-0.35, 0.0, 0.35}) {
        const Vector2d xy(x, 34.0);
        const double z = w.scene.ground_height(xy).value();
        const double pitch_up = x > 28.0 && x < 58.0 ? (dir == 0.0 ? slope : -slope) : 0.0;
        const SE3 T = robot_camera_pose(xy, dir + dyaw, 0.55, 33.0 * kPi / 180.0 - pitch_up, z);
        const RenderedFrame f = renderer.render(w.scene, api::Time(), T, 1);
        for (ObjectId l : f.labels) {
          holes += l == kNoObject;
          parapet_pixels += l != kNoObject && is_parapet[l];
        }
        ++frames;
      }
    }
  }
  EXPECT_EQ(holes, 0);
  EXPECT_GT(parapet_pixels, static_cast<std::size_t>(frames) * 640 * 480 / 50);
}

TEST(RenderTest, DynamicObstacleIsRenderedWhereItsMotionPutsIt) {
  World w = make_road_world(3);
  // A person crossing the road northwards at 1.5 m/s, reaching y = 0 at t = 4 s, 6 m ahead.
  const ObjectId person = add_person(
      w.scene, Motion::constant_velocity({6, -6}, kPi / 2, 1.5, api::Time::from_seconds(0)), 1);
  RenderOptions o = ideal_options();
  Renderer renderer(o);
  const SE3 T = look_at({0, 0, 1.0}, {6, 0, 1.0});
  auto person_pixels = [&](const RenderedFrame& f) {
    int n = 0;
    for (ObjectId l : f.labels) n += l == person;
    return n;
  };
  const RenderedFrame before = renderer.render(w.scene, api::Time::from_seconds(0.0), T, 1);
  EXPECT_EQ(person_pixels(before), 0);  // still on the sidewalk, 6 m to the right, out of view
  const RenderedFrame crossing = renderer.render(w.scene, api::Time::from_seconds(4.0), T, 1);
  EXPECT_GT(person_pixels(crossing), 2000);
  EXPECT_EQ(crossing.labels[240 * 640 + 320], person);
  // Walking sideways to the camera: its 0.5 m wide torso's side face at x = 6 - 0.25.
  EXPECT_NEAR(depth_m(crossing.depth, 320, 240), 5.75, 0.5 * kQuantum + 1e-9);
}

TEST(RenderTest, RejectsDistortedIntrinsicsAndBadOptions) {
  RenderOptions o;
  o.intrinsics.distortion = {0.1, 0, 0, 0};
  EXPECT_THROW(Renderer{o}, std::invalid_argument);
  o.intrinsics.distortion = {0, 0, 0, 0, 0};
  EXPECT_NO_THROW(Renderer{o});
  o.min_depth_m = 9.0;
  EXPECT_THROW(Renderer{o}, std::invalid_argument);
}

TEST(RenderTest, OutputImagesHaveTheApiLayout) {
  const World w = make_indoor_world(SurfaceStyle::kSparse, 1);
  RenderOptions o;
  o.intrinsics = {320, 240, 262.5, 262.5, 159.5, 119.5, {}};
  Renderer renderer(o);
  const RenderedFrame f = renderer.render(w.scene, api::Time(), robot_camera_pose(w.start_xy, 0, 0.3, 0.3), 1);
  EXPECT_EQ(f.color.format, api::PixelFormat::kRgb8);
  EXPECT_EQ(f.color.width, 320);
  EXPECT_EQ(f.color.step, 960u);
  EXPECT_EQ(f.color.data->size(), 320u * 240 * 3);
  EXPECT_EQ(f.depth.format, api::PixelFormat::kDepthU16);
  EXPECT_EQ(f.depth.depth_scale, 5000.0);
  EXPECT_EQ(f.depth.step, 640u);
  EXPECT_TRUE(f.labels.empty());
  // Buffers are reused only once released: a frame kept by the caller stays intact.
  const auto kept = *f.color.data;
  const RenderedFrame g = renderer.render(w.scene, api::Time(), robot_camera_pose(w.start_xy, 1.0, 0.3, 0.3), 2);
  EXPECT_EQ(*f.color.data, kept);
  EXPECT_NE(*g.color.data, kept);
}

}  // namespace
}  // namespace sim::render
