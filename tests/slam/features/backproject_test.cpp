#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "slam/features/lines.hpp"

namespace slam::features {
namespace {

api::CameraIntrinsics intrinsics() {
  api::CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = 525.0;
  k.fy = 525.0;
  k.cx = 319.5;
  k.cy = 239.5;
  return k;
}

Eigen::Vector2f project(const api::CameraIntrinsics& k, const Eigen::Vector3d& p) {
  return Eigen::Vector2f(static_cast<float>(k.fx * p.x() / p.z() + k.cx),
                         static_cast<float>(k.fy * p.y() / p.z() + k.cy));
}

// A 16-bit depth image (TUM scale 5000) of the plane n . p = d, with depth(u, v) from `z_of`.
template <typename F>
api::Image render_depth(const api::CameraIntrinsics& k, F z_of) {
  api::Image im;
  im.width = k.width;
  im.height = k.height;
  im.format = api::PixelFormat::kDepthU16;
  im.depth_scale = 5000.0;
  im.step = 2 * static_cast<std::size_t>(k.width);
  std::vector<std::uint8_t> bytes(im.step * k.height);
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const double z = z_of(u, v);
      const auto q = static_cast<std::uint16_t>(std::lround(std::clamp(z, 0.0, 13.0) * 5000.0));
      std::memcpy(bytes.data() + im.step * v + 2 * u, &q, 2);
    }
  }
  im.data = std::make_shared<const std::vector<std::uint8_t>>(std::move(bytes));
  return im;
}

// Depth of the plane n . p = d seen at pixel (u, v).
double plane_depth(const api::CameraIntrinsics& k, const Eigen::Vector3d& n, double d, int u,
                   int v) {
  const Eigen::Vector3d ray((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
  return d / n.dot(ray);
}

TEST(BackprojectLine, LineOnATiltedPlaneWithinOneCentimetre) {
  const auto k = intrinsics();
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.3, -1.0).normalized();
  // Two points on the plane n . p = d with d chosen so that (0, 0, 2.5) lies on it.
  const double d = n.dot(Eigen::Vector3d(0.0, 0.0, 2.5));
  auto on_plane = [&](double x, double y) {
    // Solve n.x x + n.y y + n.z z = d for z.
    return Eigen::Vector3d(x, y, (d - n.x() * x - n.y() * y) / n.z());
  };
  const Eigen::Vector3d A = on_plane(-0.6, -0.3);
  const Eigen::Vector3d B = on_plane(0.5, 0.35);
  const api::Image depth =
      render_depth(k, [&](int u, int v) { return plane_depth(k, n, d, u, v); });
  const LineSegment seg{project(k, A), project(k, B)};
  const auto line = backproject_line(seg, depth, k);
  ASSERT_TRUE(line.has_value());
  EXPECT_LT((line->start_camera - A).norm(), 0.01);
  EXPECT_LT((line->end_camera - B).norm(), 0.01);
  EXPECT_GT(line->direction().dot((B - A).normalized()), 0.9999);
  EXPECT_EQ(line->num_inliers, line->num_samples);
  EXPECT_LT(line->rms_m, 0.005);
}

TEST(BackprojectLine, RejectsDepthOutliersAndHoles) {
  const auto k = intrinsics();
  const Eigen::Vector3d n(0.0, 0.0, -1.0);  // fronto-parallel wall at z = 3
  const double d = -3.0;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  // 20% of the pixels are holes (0) and 15% wild outliers (0.5 .. 8 m).
  const api::Image depth = render_depth(k, [&](int u, int v) {
    const double r = u01(rng);
    if (r < 0.2) return 0.0;
    if (r < 0.35) return 0.5 + 7.5 * u01(rng);
    return plane_depth(k, n, d, u, v);
  });
  const Eigen::Vector3d A(-0.8, 0.2, 3.0);
  const Eigen::Vector3d B(0.7, -0.4, 3.0);
  BackprojectOptions o;
  o.across_px = 0;  // take the sampled pixel only (the outliers here are single pixels)
  const auto line = backproject_line({project(k, A), project(k, B)}, depth, k, o);
  ASSERT_TRUE(line.has_value());
  EXPECT_LT((line->start_camera - A).norm(), 0.01);
  EXPECT_LT((line->end_camera - B).norm(), 0.01);
  EXPECT_LT(line->num_inliers, line->num_samples);  // the outliers were seen and dropped
}

TEST(BackprojectLine, OccludingEdgeTakesTheForeground) {
  const auto k = intrinsics();
  // A box face at z = 1.5 covering u < 300 in front of a wall at z = 4: the vertical edge at
  // u = 299.5 belongs to the box.
  const api::Image depth = render_depth(k, [](int u, int) { return u < 300 ? 1.5 : 4.0; });
  const Eigen::Vector2f top(299.5f, 60.0f);
  const Eigen::Vector2f bottom(299.5f, 420.0f);
  const auto line = backproject_line({top, bottom}, depth, k);
  ASSERT_TRUE(line.has_value());
  const Eigen::Vector3d A((299.5 - k.cx) / k.fx * 1.5, (60.0 - k.cy) / k.fy * 1.5, 1.5);
  const Eigen::Vector3d B((299.5 - k.cx) / k.fx * 1.5, (420.0 - k.cy) / k.fy * 1.5, 1.5);
  EXPECT_LT((line->start_camera - A).norm(), 0.01);
  EXPECT_LT((line->end_camera - B).norm(), 0.01);
}

// The simulator's (and a D435i's) depth noise: sigma(z) = 1.2 mm + 1.9 mm/m^2 (z - 0.4 m)^2.
double sim_depth_sigma_m(double z) { return 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4); }

TEST(BackprojectLine, NoisyDepthGivesUnbiasedDepthAlongTheLine) {
  // A fronto-parallel wall at z = 3 m with Gaussian depth noise (14 mm at 3 m), and 24
  // horizontal segments on it. Taking the nearest of the 3 samples across a segment (as this
  // did until 2026-12-12) put the lines 0.85 sigma = 12 mm too close, a -0.4% bias that shrank
  // OMFF's trajectories; the mean over 24 lines of 40 samples each is good to ~1 mm.
  const auto k = intrinsics();
  const double z_wall = 3.0;
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, sim_depth_sigma_m(z_wall));
  const api::Image depth = render_depth(k, [&](int, int) { return z_wall + noise(rng); });
  double sum_z = 0.0, sum_length_m = 0.0;
  int lines = 0;
  for (int i = 0; i < 24; ++i) {
    const float v = 40.0f + 16.0f * static_cast<float>(i);
    const Eigen::Vector2f a(60.0f, v), b(580.0f, v + 5.0f);
    const auto line = backproject_line({a, b}, depth, k);
    ASSERT_TRUE(line.has_value()) << "segment " << i;
    sum_z += 0.5 * (line->start_camera.z() + line->end_camera.z());
    sum_length_m += line->length_m();
    ++lines;
  }
  const double mean_z = sum_z / lines;
  EXPECT_NEAR(mean_z, z_wall, 0.003);
  // The metric length follows: (520 px, 5 px) at 3 m and fx = 525.
  const double true_length_m = std::hypot(520.0, 5.0) / k.fx * z_wall;
  EXPECT_NEAR(sum_length_m / lines / true_length_m, 1.0, 0.001);
}

TEST(BackprojectLine, OccludingEdgeWithNoisyDepthStillTakesTheForeground) {
  // The nearest surface across the segment, averaged: a noisy box face at 1.5 m in front of a
  // noisy wall at 4 m gives the box's depth, not a mix of the two.
  const auto k = intrinsics();
  std::mt19937 rng(5);
  std::normal_distribution<double> n01(0.0, 1.0);
  const api::Image depth = render_depth(k, [&](int u, int) {
    const double z = u < 300 ? 1.5 : 4.0;
    return z + sim_depth_sigma_m(z) * n01(rng);
  });
  const auto line = backproject_line({Eigen::Vector2f(299.5f, 60.0f), Eigen::Vector2f(299.5f, 420.0f)}, depth, k);
  ASSERT_TRUE(line.has_value());
  EXPECT_NEAR(line->start_camera.z(), 1.5, 0.01);
  EXPECT_NEAR(line->end_camera.z(), 1.5, 0.01);
}

TEST(BackprojectLine, NoDepthGivesNulloptAndBadInputThrows) {
  const auto k = intrinsics();
  const api::Image none = render_depth(k, [](int, int) { return 0.0; });
  const LineSegment seg{Eigen::Vector2f(100, 100), Eigen::Vector2f(300, 200)};
  EXPECT_FALSE(backproject_line(seg, none, k).has_value());
  // Depth of another size than the calibration.
  api::CameraIntrinsics small = k;
  small.width = 320;
  small.height = 240;
  const api::Image half = render_depth(small, [](int, int) { return 2.0; });
  EXPECT_THROW(backproject_line(seg, half, k), std::invalid_argument);
  // Not a depth image.
  api::Image color = none;
  color.format = api::PixelFormat::kMono8;
  EXPECT_THROW(backproject_line(seg, color, k), std::invalid_argument);
  EXPECT_THROW(backproject_line(seg, api::Image{}, k), std::invalid_argument);
  // A degenerate segment: nullopt.
  const api::Image wall = render_depth(k, [](int, int) { return 2.0; });
  EXPECT_FALSE(backproject_line({Eigen::Vector2f(5, 5), Eigen::Vector2f(5.5f, 5)}, wall, k));
}

}  // namespace
}  // namespace slam::features
