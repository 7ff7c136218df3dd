// Pose-only optimization recovers a perturbed pose from synthetic observations of each kind,
// with outliers among them, and flags those outliers.

#include "slam/rgbd/pose_optimizer.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <random>

#include "slam/geometry/so3.hpp"

namespace slam::rgbd {
namespace {

const PinholeIntrinsics kCam{615.0, 615.0, 319.5, 239.5};

Eigen::Vector2d project(const Eigen::Isometry3d& T_cw, const Eigen::Vector3d& pw) {
  const Eigen::Vector3d pc = T_cw * pw;
  return {kCam.fx * pc.x() / pc.z() + kCam.cx, kCam.fy * pc.y() / pc.z() + kCam.cy};
}

struct Scene {
  Eigen::Isometry3d T_cw_true = Eigen::Isometry3d::Identity();
  PoseProblem problem;
  std::vector<bool> point_is_outlier, line_is_outlier;
};

Eigen::Isometry3d true_pose() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = geometry::SO3::exp(Eigen::Vector3d(0.1, -0.2, 0.05)).matrix();
  T.translation() = Eigen::Vector3d(0.3, -0.1, 0.2);
  return T;
}

Eigen::Isometry3d perturbed(const Eigen::Isometry3d& T, double meters, double radians) {
  Eigen::Isometry3d P = T;
  P.linear() = geometry::SO3::exp(Eigen::Vector3d(radians, -radians, 0.5 * radians)).matrix() * T.linear();
  P.translation() += Eigen::Vector3d(meters, -meters, 0.5 * meters);
  return P;
}

void add_points(Scene* s, std::mt19937& rng, int n, double outlier_fraction) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.7);
  const Eigen::Isometry3d T_wc = s->T_cw_true.inverse();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d pc(1.5 * u(rng), 1.0 * u(rng), 3.0 + 1.5 * u(rng));
    PointMatch m;
    m.p_world_m = T_wc * pc;
    const bool outlier = i < static_cast<int>(outlier_fraction * n);
    m.uv_px = outlier ? Eigen::Vector2d(320 + 300 * u(rng), 240 + 220 * u(rng))
                      : project(s->T_cw_true, m.p_world_m) + Eigen::Vector2d(noise(rng), noise(rng));
    m.sigma_px = 1.0;
    s->problem.points.push_back(m);
    s->point_is_outlier.push_back(outlier);
  }
}

Eigen::Vector3d line_through(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector3d l = Eigen::Vector3d(a.x(), a.y(), 1.0).cross(Eigen::Vector3d(b.x(), b.y(), 1.0));
  return l / l.head<2>().norm();
}

void add_lines(Scene* s, std::mt19937& rng, int n, int outliers) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.7);
  const Eigen::Isometry3d T_wc = s->T_cw_true.inverse();
  for (int i = 0; i < n; ++i) {
    // Segments along the three axes, so that the lines constrain every direction.
    const Eigen::Vector3d c(1.2 * u(rng), 0.8 * u(rng), 3.0 + u(rng));
    Eigen::Vector3d dir = Eigen::Vector3d::Unit(i % 3) * 0.6;
    LineMatch m;
    m.start_world_m = T_wc * (c - dir);
    m.end_world_m = T_wc * (c + dir);
    const bool outlier = i < outliers;
    const Eigen::Vector2d a = outlier ? Eigen::Vector2d(320 + 300 * u(rng), 240 + 200 * u(rng))
                                      : project(s->T_cw_true, m.start_world_m) + Eigen::Vector2d(noise(rng), noise(rng));
    const Eigen::Vector2d b = outlier ? Eigen::Vector2d(320 + 300 * u(rng), 240 + 200 * u(rng))
                                      : project(s->T_cw_true, m.end_world_m) + Eigen::Vector2d(noise(rng), noise(rng));
    m.coeffs = line_through(a, b);
    m.sigma_px = 1.0;
    s->problem.lines.push_back(m);
    s->line_is_outlier.push_back(outlier);
  }
}

// Floor and two walls of a room, world frame: n . x + d = 0.
void add_room_planes(Scene* s, std::mt19937& rng) {
  std::normal_distribution<double> noise(0.0, 0.003);
  const std::vector<std::pair<Eigen::Vector3d, double>> planes = {
      {Eigen::Vector3d::UnitY(), -1.2}, {Eigen::Vector3d::UnitZ(), -5.0}, {Eigen::Vector3d::UnitX(), 2.0}};
  for (const auto& [nw, dw] : planes) {
    PlaneMatch m;
    m.normal_world = nw;
    m.offset_world_m = dw;
    const Eigen::Vector3d nc = s->T_cw_true.linear() * nw;
    m.normal_camera = (nc + Eigen::Vector3d(noise(rng), noise(rng), noise(rng))).normalized();
    m.offset_camera_m = dw - nc.dot(s->T_cw_true.translation()) + noise(rng);
    m.information = Eigen::Vector3d(1.0 / (0.005 * 0.005), 1.0 / (0.005 * 0.005), 1.0 / (0.01 * 0.01)).asDiagonal();
    s->problem.planes.push_back(m);
  }
}

void expect_close(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double meters, double radians) {
  EXPECT_LT((a.translation() - b.translation()).norm(), meters);
  EXPECT_LT(Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle(), radians);
}

TEST(PoseOptimizer, RecoversPoseFromPointsWithOutliers) {
  std::mt19937 rng(11);
  Scene s;
  s.T_cw_true = true_pose();
  s.problem.camera = kCam;
  add_points(&s, rng, 300, 0.2);
  const PoseResult r = optimize_pose(s.problem, perturbed(s.T_cw_true, 0.05, 0.05));
  EXPECT_TRUE(r.converged);
  expect_close(r.T_camera_world, s.T_cw_true, 0.01, 0.003);
  int wrong = 0;
  for (std::size_t i = 0; i < s.point_is_outlier.size(); ++i) wrong += r.point_inlier[i] == s.point_is_outlier[i];
  EXPECT_LE(wrong, 15);  // about 5% of inliers fall beyond the 95% threshold by construction
  for (std::size_t i = 0; i < s.point_is_outlier.size(); ++i) {
    if (s.point_is_outlier[i]) {
      EXPECT_FALSE(r.point_inlier[i]) << i;
    }
  }
}

TEST(PoseOptimizer, RecoversPoseFromLinesAndPlanesWithoutPoints) {
  std::mt19937 rng(12);
  Scene s;
  s.T_cw_true = true_pose();
  s.problem.camera = kCam;
  add_lines(&s, rng, 24, 4);
  add_room_planes(&s, rng);
  const PoseResult r = optimize_pose(s.problem, perturbed(s.T_cw_true, 0.05, 0.04));
  EXPECT_TRUE(r.converged);
  expect_close(r.T_camera_world, s.T_cw_true, 0.01, 0.004);
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(r.line_inlier[i]) << i;
  EXPECT_EQ(r.plane_inliers, 3);
  // Three independent planes and lines on all axes constrain all six directions.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(r.visual_information);
  EXPECT_GT(es.eigenvalues()(0), 100.0);
}

TEST(PoseOptimizer, RecoversPoseFromAllKindsTogether) {
  std::mt19937 rng(13);
  Scene s;
  s.T_cw_true = true_pose();
  s.problem.camera = kCam;
  add_points(&s, rng, 40, 0.25);  // points starve: 30 good ones
  add_lines(&s, rng, 12, 2);
  add_room_planes(&s, rng);
  ManhattanMatch mm;
  mm.R_world_manhattan = Eigen::Matrix3d::Identity();
  mm.R_camera_manhattan = geometry::SO3::exp(Eigen::Vector3d(0.002, -0.001, 0.001)).matrix() * s.T_cw_true.linear();
  mm.sigma_rad = 0.01;
  s.problem.manhattan = mm;
  const PoseResult r = optimize_pose(s.problem, perturbed(s.T_cw_true, 0.06, 0.05));
  EXPECT_TRUE(r.converged);
  expect_close(r.T_camera_world, s.T_cw_true, 0.01, 0.004);
  EXPECT_TRUE(r.manhattan_inlier);
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(r.point_inlier[i]) << i;
  for (int i = 0; i < 2; ++i) EXPECT_FALSE(r.line_inlier[i]) << i;
}

TEST(PoseOptimizer, OnePlaneLeavesThreeDirectionsToThePrior) {
  std::mt19937 rng(14);
  Scene s;
  s.T_cw_true = true_pose();
  s.problem.camera = kCam;
  add_room_planes(&s, rng);
  s.problem.planes.resize(1);  // the floor alone
  PosePrior prior;
  prior.T_camera_world = perturbed(s.T_cw_true, 0.02, 0.01);
  prior.information = Eigen::Matrix<double, 6, 6>::Identity() * 1.0;
  s.problem.prior = prior;
  const PoseResult r = optimize_pose(s.problem, prior.T_camera_world);
  EXPECT_TRUE(r.converged);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(r.visual_information);
  EXPECT_LT(es.eigenvalues()(2), 1e-6);  // x, z along the floor and yaw about its normal: free
  EXPECT_GT(es.eigenvalues()(3), 1e3);
  // The floor's distance is restored (the camera's offset along the floor normal).
  const Eigen::Vector3d nc = r.T_camera_world.linear() * Eigen::Vector3d::UnitY();
  const double dc = -1.2 - nc.dot(r.T_camera_world.translation());
  EXPECT_NEAR(dc, s.problem.planes[0].offset_camera_m, 0.002);
}

TEST(PoseOptimizer, NoObservationsKeepsTheInitialPose) {
  PoseProblem p;
  const Eigen::Isometry3d T = true_pose();
  const PoseResult r = optimize_pose(p, T);
  EXPECT_TRUE(r.T_camera_world.isApprox(T));
  EXPECT_FALSE(r.converged);
}

}  // namespace
}  // namespace slam::rgbd
