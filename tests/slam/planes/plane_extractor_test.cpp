#include "slam/planes/plane_extractor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "synthetic_depth.hpp"

namespace slam::planes {
namespace {

using testing::WorldPlane;

constexpr double kDeg = M_PI / 180.0;

api::CameraIntrinsics d435() {
  api::CameraIntrinsics K;
  K.width = 640;
  K.height = 480;
  K.fx = K.fy = 615.0;
  K.cx = 319.5;
  K.cy = 239.5;
  return K;
}

// Floor z = 0 and two walls x = 1.8 and y = 1.6 (world, z up); the camera 0.55 m above the floor
// looking toward the corner (yaw 40 deg), tilted 30 deg down.
struct RoomCorner {
  std::vector<WorldPlane> world = {
      {Eigen::Vector3d(0, 0, 1), 0.0, {}},
      {Eigen::Vector3d(1, 0, 0), -1.8, {}},
      {Eigen::Vector3d(0, 1, 0), -1.6, {}},
  };
  geometry::SE3 T_world_camera = testing::camera_pose(Eigen::Vector3d(0, 0, 0.55), 40 * kDeg,
                                                      30 * kDeg);
};

// Index of the extracted plane closest to the true (n, d), or -1.
int find_plane(const PlaneExtractionResult& r, const Eigen::Vector4d& truth) {
  int best = -1;
  double best_cost = 1e9;
  for (int i = 0; i < static_cast<int>(r.planes.size()); ++i) {
    const auto& p = r.planes[i];
    const double cost = std::acos(std::clamp(p.normal.dot(truth.head<3>()), -1.0, 1.0)) +
                        std::abs(p.d_m - truth(3));
    if (cost < best_cost) {
      best_cost = cost;
      best = i;
    }
  }
  return best;
}

void expect_three_planes(bool noisy, int downsample) {
  const RoomCorner room;
  const api::CameraIntrinsics K = d435();
  const auto rendered = testing::render_depth(K, room.T_world_camera, room.world, noisy, 42);
  // Every plane must be visible over a good part of the image for the test to mean anything.
  // Counted at the processing resolution (every downsample-th pixel).
  std::array<int, 3> visible{};
  for (int v = 0; v < K.height; v += downsample)
    for (int u = 0; u < K.width; u += downsample)
      if (const int o = rendered.owner[v * K.width + u]; o >= 0) ++visible[o];
  for (int k = 0; k < 3; ++k)
    ASSERT_GT(visible[k] * downsample * downsample, 20000) << "plane " << k << " barely visible";

  PlaneExtractionOptions opt;
  opt.downsample = downsample;
  PlaneExtractor ex(opt, K);
  const PlaneExtractionResult r = ex.extract(rendered.depth);
  ASSERT_EQ(r.status, PlaneExtractionStatus::kOk) << r.message;
  ASSERT_EQ(r.planes.size(), 3u);
  std::array<bool, 3> used{};
  std::array<Eigen::Vector4d, 3> truth_of_label;  // by label - 1
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector4d truth = testing::plane_in_camera(room.world[k], room.T_world_camera);
    const int i = find_plane(r, truth);
    ASSERT_GE(i, 0);
    EXPECT_FALSE(used[i]) << "two true planes matched one extracted plane";
    used[i] = true;
    truth_of_label[i] = truth;
    const Plane& p = r.planes[i];
    const double angle = std::acos(std::clamp(p.normal.dot(truth.head<3>()), -1.0, 1.0));
    EXPECT_LT(angle, 1.0 * kDeg) << "plane " << k;
    EXPECT_LT(std::abs(p.d_m - truth(3)), 0.01) << "plane " << k;
    EXPECT_LT(p.normal.dot(p.centroid_m), 0.0) << "normal must point toward the camera";
    // Most of the plane's pixels are inliers (a few may go to the neighbour at the corners).
    EXPECT_GT(p.inlier_count, 0.8 * visible[k]) << "plane " << k;
    EXPECT_LE(p.inlier_count, 1.01 * visible[k]) << "plane " << k;
    EXPECT_EQ(p.label, i + 1);
  }
  // Labels at the processing resolution: a pixel labelled k either belongs to true plane k or
  // lies within the inlier band of plane k (next to the intersection line: its exact 3D point is
  // within the refinement threshold of plane k, 3 sigma(z) + 2 mm).
  ASSERT_FALSE(r.labels.empty());
  EXPECT_EQ(r.labels.width, K.width / downsample);
  EXPECT_EQ(r.labels.height, K.height / downsample);
  EXPECT_EQ(r.label_downsample, downsample);
  const auto exact = testing::render_depth(K, room.T_world_camera, room.world, false);
  std::array<int, 4> total{}, foreign{}, far_foreign{};
  for (int v = 0; v < r.labels.height; ++v) {
    for (int u = 0; u < r.labels.width; ++u) {
      const int lab = (*r.labels.data)[v * r.labels.step + u];
      if (lab == 0) continue;
      ++total[lab];
      const int fu = u * downsample, fv = v * downsample;
      const int owner = rendered.owner[fv * K.width + fu];
      ASSERT_GE(owner, 0);
      if (truth_of_label[lab - 1] ==
          testing::plane_in_camera(room.world[owner], room.T_world_camera))
        continue;
      ++foreign[lab];
      std::uint16_t raw;
      std::memcpy(&raw, exact.depth.data->data() + 2 * (fv * K.width + fu), 2);
      const double z = raw / 5000.0;
      const Eigen::Vector3d p((fu - K.cx) / K.fx * z, (fv - K.cy) / K.fy * z, z);
      const Eigen::Vector4d& t = truth_of_label[lab - 1];
      // The band, widened by the noise's bound (3.5 sigma) when the depth is noisy.
      const double band = opt.refine_sigma_factor * opt.noise.sigma_m(z) + opt.merge_margin_m +
                          (noisy ? 3.5 * opt.noise.sigma_m(z) : 0.0);
      if (std::abs(t.head<3>().dot(p) + t(3)) > band + 1e-3) ++far_foreign[lab];
    }
  }
  for (int lab = 1; lab <= 3; ++lab) {
    EXPECT_EQ(total[lab], r.planes[lab - 1].inlier_count);
    EXPECT_LT(foreign[lab], 0.02 * total[lab]) << "label " << lab;
    EXPECT_EQ(far_foreign[lab], 0) << "label " << lab;
  }
}

TEST(PlaneExtractor, ThreePlanesExactDepthHalfResolution) { expect_three_planes(false, 2); }
TEST(PlaneExtractor, ThreePlanesNoisyDepthHalfResolution) { expect_three_planes(true, 2); }
TEST(PlaneExtractor, ThreePlanesNoisyDepthFullResolution) { expect_three_planes(true, 1); }

TEST(PlaneExtractor, HolesAndDepthStepDoNotMergePlanes) {
  // Two parallel fronto-parallel walls, 2.0 m on the left, 2.0 m + step on the right (the edge
  // on a block boundary and inside a block), with holes: a square, a stripe crossing the step
  // and 1% scattered missing pixels. Neither the step nor the holes may produce a plane mixing
  // the two walls. A 5 cm step at 2 m is about 8 sigma of the depth noise there.
  const api::CameraIntrinsics K = d435();
  const geometry::SE3 T_world_camera;  // camera = world
  for (double edge_x : {0.0, 0.13}) {
    for (double step : {0.05, 0.3}) {
      SCOPED_TRACE("edge x " + std::to_string(edge_x) + " step " + std::to_string(step));
      const std::vector<WorldPlane> world = {
          {Eigen::Vector3d(0, 0, 1), -2.0,
           [edge_x](const Eigen::Vector3d& p) { return p.x() < edge_x; }},
          {Eigen::Vector3d(0, 0, 1), -(2.0 + step),
           [edge_x](const Eigen::Vector3d& p) { return p.x() >= edge_x; }},
      };
      const auto rendered = testing::render_depth(K, T_world_camera, world, true, 7);
      std::mt19937 rng(3);
      std::uniform_real_distribution<double> U(0.0, 1.0);
      std::vector<std::uint8_t> sprinkle(K.width * K.height);
      for (auto& x : sprinkle) x = U(rng) < 0.01;
      const api::Image depth = testing::punch_holes(rendered.depth, [&](int u, int v) {
        return (u > 100 && u < 180 && v > 150 && v < 230) || (v > 300 && v < 312) ||
               sprinkle[v * K.width + u];
      });
      PlaneExtractor ex(PlaneExtractionOptions{}, K);
      const auto r = ex.extract(depth);
      ASSERT_EQ(r.status, PlaneExtractionStatus::kOk);
      ASSERT_EQ(r.planes.size(), 2u);
      for (const Plane& p : r.planes) {
        // Each plane is one of the two walls, within 1 deg and 1 cm: never a blend.
        EXPECT_LT(std::acos(std::min(1.0, -p.normal.z())), 1.0 * kDeg);
        const double e = std::min(std::abs(p.d_m - 2.0), std::abs(p.d_m - 2.0 - step));
        EXPECT_LT(e, 0.01) << "d " << p.d_m;
      }
      EXPECT_GT(std::abs(r.planes[0].d_m - r.planes[1].d_m), step - 0.01);
      // And the labels never mix the two walls: all pixels of a label belong to one wall.
      ASSERT_FALSE(r.labels.empty());
      for (int lab = 1; lab <= 2; ++lab) {
        std::array<int, 2> count{};
        for (int v = 0; v < r.labels.height; ++v)
          for (int u = 0; u < r.labels.width; ++u)
            if ((*r.labels.data)[v * r.labels.step + u] == lab) {
              const int owner =
                  rendered.owner[v * r.label_downsample * K.width + u * r.label_downsample];
              ASSERT_GE(owner, 0);
              ++count[owner];
            }
        EXPECT_EQ(std::min(count[0], count[1]), 0) << "label " << lab;
        EXPECT_GT(std::max(count[0], count[1]), 20000) << "label " << lab;
      }
    }
  }
}

TEST(PlaneExtractor, CoplanarPiecesCutByAHoleAreMergedOnlyWhenAsked) {
  // A wall at 2.5 m with a 30 px wide vertical stripe of missing depth: AHC sees two pieces.
  const api::CameraIntrinsics K = d435();
  const std::vector<WorldPlane> world = {
      {Eigen::Vector3d(0.3, 0, 1).normalized(), -2.5, {}}};
  const auto rendered = testing::render_depth(K, geometry::SE3(), world, true, 12);
  const api::Image cut =
      testing::punch_holes(rendered.depth, [](int u, int) { return u >= 300 && u < 330; });
  PlaneExtractionOptions opt;
  opt.merge_coplanar = false;
  PlaneExtractor apart(opt, K);
  const auto r_apart = apart.extract(cut);
  ASSERT_EQ(r_apart.planes.size(), 2u);
  opt.merge_coplanar = true;
  PlaneExtractor merged(opt, K);
  const auto r = merged.extract(cut);
  ASSERT_EQ(r.planes.size(), 1u);
  EXPECT_EQ(r.planes[0].inlier_count,
            r_apart.planes[0].inlier_count + r_apart.planes[1].inlier_count);
  EXPECT_NEAR(r.planes[0].d_m, 2.5, 0.01);
  // Both sides carry the one label.
  const auto& lab = *r.labels.data;
  EXPECT_EQ(lab[100 * r.labels.step + 50], 1);
  EXPECT_EQ(lab[100 * r.labels.step + 250], 1);
}

TEST(PlaneExtractor, MinPlanePixelsDropsSmallPatches) {
  // A 2 m wall with a small box face (about 60 x 60 px) 40 cm in front of it.
  const api::CameraIntrinsics K = d435();
  const std::vector<WorldPlane> world = {
      {Eigen::Vector3d(0, 0, 1), -2.0, {}},
      {Eigen::Vector3d(0, 0, 1), -1.6,
       [](const Eigen::Vector3d& p) { return std::abs(p.x()) < 0.08 && std::abs(p.y()) < 0.08; }},
  };
  const auto rendered = testing::render_depth(K, geometry::SE3(), world, true, 5);
  PlaneExtractionOptions opt;
  PlaneExtractor ex(opt, K);
  const auto r = ex.extract(rendered.depth);
  ASSERT_EQ(r.planes.size(), 1u);
  EXPECT_NEAR(r.planes[0].d_m, 2.0, 0.01);
  opt.min_plane_pixels = 1000;  // the box face (~3700 px, less its rejected border) is kept
  PlaneExtractor ex_small(opt, K);
  const auto r2 = ex_small.extract(rendered.depth);
  ASSERT_EQ(r2.planes.size(), 2u);
  EXPECT_NEAR(r2.planes[1].d_m, 1.6, 0.01);
}

TEST(PlaneExtractor, CovarianceShrinksWithMoreInliers) {
  // The same wall seen whole and through a window: fewer inliers, larger covariance.
  const api::CameraIntrinsics K = d435();
  const std::vector<WorldPlane> world = {
      {Eigen::Vector3d(0.2, 0, 1).normalized(), -2.0, {}}};
  const auto rendered = testing::render_depth(K, geometry::SE3(), world, true, 9);
  const api::Image window = testing::punch_holes(rendered.depth, [](int u, int v) {
    return u < 220 || u >= 420 || v < 140 || v >= 340;
  });
  PlaneExtractor ex(PlaneExtractionOptions{}, K);
  const auto whole = ex.extract(rendered.depth);
  const auto part = ex.extract(window);
  ASSERT_EQ(whole.planes.size(), 1u);
  ASSERT_EQ(part.planes.size(), 1u);
  EXPECT_GT(whole.planes[0].inlier_count, 4 * part.planes[0].inlier_count);
  const Eigen::Matrix3d Cw = covariance_minimal(whole.planes[0]);
  const Eigen::Matrix3d Cp = covariance_minimal(part.planes[0]);
  for (int k = 0; k < 3; ++k) EXPECT_LT(Cw(k, k), Cp(k, k)) << "k=" << k;
  EXPECT_LT(Cw.determinant(), Cp.determinant());
  // And the covariance is not absurd: the true plane is within 5 sigma of the estimate in d.
  // (the world plane's normal is unit and its offset -2: the camera is 2 m from it).
  EXPECT_LT(std::abs(whole.planes[0].d_m - 2.0) / std::sqrt(Cw(2, 2)), 5.0);
}

TEST(PlaneExtractor, Float32DepthWithNanGivesSamePlanes) {
  const RoomCorner room;
  const api::CameraIntrinsics K = d435();
  const auto rendered = testing::render_depth(K, room.T_world_camera, room.world, true, 4);
  auto buf = std::make_shared<std::vector<std::uint8_t>>(K.width * K.height * 4);
  for (int i = 0; i < K.width * K.height; ++i) {
    std::uint16_t raw;
    std::memcpy(&raw, rendered.depth.data->data() + 2 * i, 2);
    float z = raw / 5000.0f;
    if (i % 97 == 0) z = std::nanf("");
    std::memcpy(buf->data() + 4 * i, &z, 4);
  }
  api::Image f32;
  f32.width = K.width;
  f32.height = K.height;
  f32.format = api::PixelFormat::kDepthF32;
  f32.step = K.width * 4;
  f32.data = buf;
  PlaneExtractor ex(PlaneExtractionOptions{}, K);  // the NaNs: 1% of the pixels
  const auto r = ex.extract(f32);
  ASSERT_EQ(r.status, PlaneExtractionStatus::kOk);
  ASSERT_EQ(r.planes.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector4d truth = testing::plane_in_camera(room.world[k], room.T_world_camera);
    const Plane& p = r.planes[find_plane(r, truth)];
    EXPECT_LT(std::acos(std::min(1.0, p.normal.dot(truth.head<3>()))), 1.0 * kDeg);
    EXPECT_LT(std::abs(p.d_m - truth(3)), 0.01);
  }
}

TEST(PlaneExtractor, BadInputGivesStatusNotCrash) {
  const api::CameraIntrinsics K = d435();
  PlaneExtractor ex(PlaneExtractionOptions{}, K);
  EXPECT_EQ(ex.extract(api::Image{}).status, PlaneExtractionStatus::kEmptyDepth);

  api::Image zeros;
  zeros.width = K.width;
  zeros.height = K.height;
  zeros.format = api::PixelFormat::kDepthU16;
  zeros.step = K.width * 2;
  zeros.data = std::make_shared<std::vector<std::uint8_t>>(K.width * K.height * 2, 0);
  const auto r0 = ex.extract(zeros);
  EXPECT_EQ(r0.status, PlaneExtractionStatus::kNoValidDepth);
  EXPECT_TRUE(r0.planes.empty());

  api::Image small = zeros;
  small.width = 320;
  small.height = 240;
  small.step = 640;
  const auto rs = ex.extract(small);
  EXPECT_EQ(rs.status, PlaneExtractionStatus::kSizeMismatch);
  EXPECT_NE(rs.message.find("320x240"), std::string::npos) << rs.message;

  api::Image mono = zeros;
  mono.format = api::PixelFormat::kMono8;
  mono.step = K.width;
  EXPECT_EQ(ex.extract(mono).status, PlaneExtractionStatus::kBadFormat);

  api::Image short_buffer = zeros;
  short_buffer.data = std::make_shared<std::vector<std::uint8_t>>(1000, 0);
  EXPECT_EQ(ex.extract(short_buffer).status, PlaneExtractionStatus::kBadFormat);

  api::Image bad_scale = zeros;
  bad_scale.depth_scale = 0.0;
  EXPECT_EQ(ex.extract(bad_scale).status, PlaneExtractionStatus::kBadFormat);

  EXPECT_STREQ(to_string(PlaneExtractionStatus::kSizeMismatch),
               "depth size differs from the intrinsics");
  // After bad frames the extractor still works.
  const RoomCorner room;
  const auto rendered = testing::render_depth(K, room.T_world_camera, room.world, false);
  EXPECT_EQ(ex.extract(rendered.depth).planes.size(), 3u);
}

TEST(PlaneExtractor, RejectsBadOptionsAndIntrinsics) {
  const api::CameraIntrinsics K = d435();
  PlaneExtractionOptions o;
  o.downsample = 3;
  EXPECT_THROW(PlaneExtractor(o, K), std::invalid_argument);
  o = {};
  o.block_size_px = 1;
  EXPECT_THROW(PlaneExtractor(o, K), std::invalid_argument);
  o = {};
  o.min_depth_m = 5.0;
  o.max_depth_m = 4.0;
  EXPECT_THROW(PlaneExtractor(o, K), std::invalid_argument);
  o = {};
  o.merge_sigma_factor = -1.0;
  EXPECT_THROW(PlaneExtractor(o, K), std::invalid_argument);
  api::CameraIntrinsics bad = K;
  bad.fx = 0.0;
  EXPECT_THROW(PlaneExtractor(PlaneExtractionOptions{}, bad), std::invalid_argument);
}

TEST(PlaneExtractor, WithoutRefinementStillFindsPlanes) {
  const RoomCorner room;
  const api::CameraIntrinsics K = d435();
  const auto rendered = testing::render_depth(K, room.T_world_camera, room.world, true, 8);
  PlaneExtractionOptions opt;
  opt.refine = false;
  PlaneExtractor ex(opt, K);
  const auto r = ex.extract(rendered.depth);
  ASSERT_EQ(r.planes.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector4d truth = testing::plane_in_camera(room.world[k], room.T_world_camera);
    const Plane& p = r.planes[find_plane(r, truth)];
    EXPECT_LT(std::acos(std::min(1.0, p.normal.dot(truth.head<3>()))), 1.0 * kDeg);
    EXPECT_LT(std::abs(p.d_m - truth(3)), 0.01);
  }
}

}  // namespace
}  // namespace slam::planes
