// Triangulation of keypoints without depth between two keyframes: the matched candidates give
// their world points, a candidate whose descriptor matches but whose position is off the
// epipolar line is not triangulated, and a pair without baseline gives nothing.

#include "triangulation.hpp"

#include <gtest/gtest.h>

#include <random>

#include "slam/geometry/so3.hpp"

namespace slam::rgbd::internal {
namespace {

const Pinhole kK{615.0, 615.0, 319.5, 239.5};

map::Descriptor random_descriptor(std::mt19937& rng) {
  map::Descriptor d;
  for (auto& b : d) b = static_cast<std::uint8_t>(rng() & 0xff);
  return d;
}

Eigen::Isometry3d camera_at(const Eigen::Vector3d& c, double yaw) {
  // Looking along world +x (z_cam = x_world, x_cam = -y_world, y_cam = -z_world), turned by yaw.
  Eigen::Matrix3d R_wc;
  R_wc << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d T_wc = Eigen::Isometry3d::Identity();
  T_wc.linear() = geometry::SO3::exp(Eigen::Vector3d(0, 0, yaw)).matrix() * R_wc;
  T_wc.translation() = c;
  return T_wc.inverse();
}

bool project(const Eigen::Isometry3d& T_cw, const Eigen::Vector3d& p, Eigen::Vector2d* uv) {
  const Eigen::Vector3d pc = T_cw * p;
  if (pc.z() <= 0.1) return false;
  *uv = Eigen::Vector2d(kK.fx * pc.x() / pc.z() + kK.cx, kK.fy * pc.y() / pc.z() + kK.cy);
  return uv->x() >= 0 && uv->y() >= 0 && uv->x() < 640 && uv->y() < 480;
}

struct Pair {
  TriangulationView a, b;
  std::vector<Eigen::Vector3d> truth;  // per candidate of a
};

// Points 7-12 m ahead (beyond the depth range), seen from two cameras about 0.6 m apart, side
// by side (driving straight at them would put them near the epipole, without parallax).
Pair make_pair(double baseline_m, int n) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Pair p;
  p.a.keyframe = 1;
  p.b.keyframe = 2;
  p.a.T_camera_world = camera_at({0, 0, 0.3}, 0.0);
  p.b.T_camera_world = camera_at({0.2 * baseline_m, baseline_m, 0.3}, 0.05);  // mostly sideways
  int k = 0;
  while (static_cast<int>(p.truth.size()) < n) {
    const Eigen::Vector3d P(9.5 + 2.5 * u(rng), 3.0 * u(rng), 0.3 + 1.5 * u(rng));
    Eigen::Vector2d ua, ub;
    if (!project(p.a.T_camera_world, P, &ua) || !project(p.b.T_camera_world, P, &ub)) continue;
    const map::Descriptor d = random_descriptor(rng);
    map::KeyPointObs ka, kb;
    ka.uv_px = ua;
    kb.uv_px = ub;
    p.a.index.push_back(k);
    p.a.keypoints.push_back(ka);
    p.a.descriptors.push_back(d);
    p.b.index.push_back(100 + k);
    p.b.keypoints.push_back(kb);
    p.b.descriptors.push_back(d);
    p.truth.push_back(P);
    ++k;
  }
  return p;
}

TEST(Triangulation, MatchedCandidatesGiveTheirWorldPoints) {
  const Pair p = make_pair(0.6, 40);
  const auto points = triangulate(p.a, p.b, kK, TriangulationOptions{});
  ASSERT_EQ(points.size(), p.truth.size());
  for (const auto& t : points) {
    ASSERT_GE(t.index_a, 0);
    EXPECT_EQ(t.index_b, 100 + t.index_a);  // matched to its own counterpart
    EXPECT_LT((t.p_world_m - p.truth[static_cast<std::size_t>(t.index_a)]).norm(), 1e-6);
  }
}

TEST(Triangulation, AMatchOffTheEpipolarLineIsRejected) {
  Pair p = make_pair(0.6, 10);
  p.b.keypoints[3].uv_px.y() += 25.0;  // same descriptor, wrong place
  const auto points = triangulate(p.a, p.b, kK, TriangulationOptions{});
  EXPECT_EQ(points.size(), p.truth.size() - 1);
  for (const auto& t : points) EXPECT_NE(t.index_a, 3);
}

TEST(Triangulation, NoBaselineNoPoints) {
  const Pair p = make_pair(0.01, 10);
  EXPECT_TRUE(triangulate(p.a, p.b, kK, TriangulationOptions{}).empty());
}

TEST(Triangulation, ViewOffersOnlyKeypointsWithoutAMapPoint) {
  auto features = std::make_shared<map::FrameFeatures>();
  features->points.resize(3);
  features->point_descriptors.resize(3);
  map::KeyFrame kf;
  kf.id = 7;
  kf.features = features;
  kf.point_ids = {map::kNoId, 42, map::kNoId};
  const TriangulationView v = triangulation_view(kf);
  EXPECT_EQ(v.keyframe, 7);
  EXPECT_EQ(v.index, (std::vector<int>{0, 2}));
}

}  // namespace
}  // namespace slam::rgbd::internal
