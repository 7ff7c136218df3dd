#include "slam/eval/ate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>

#include "eval_test_util.hpp"
#include "slam/eval/error.hpp"
#include "slam/io/trajectory.hpp"

namespace slam::eval {
namespace {

using testing::helix;
using testing::moved;
using testing::pose_at;
using testing::some_rigid_transform;

const char* const kFr1Xyz = ROBOT_SHARED_DATA_DIR "/trajectories/rgbd_dataset_freiburg1_xyz.txt";

TEST(AteTest, HandComputedSquare) {
  // Ground truth: the corners (1,1), (-1,1), (-1,-1), (1,-1) of a square (z = 0).
  // Estimate: the corners scaled radially by 1.3, 0.9, 1.3, 0.9 (zero mean, and the
  // cross-covariance sum s_i g_i g_i^T is symmetric positive definite, so the best rotation is the
  // identity), then moved into another frame by a rigid transform that the alignment must undo.
  // Errors: |s_i - 1| * sqrt(2) = 0.3 sqrt2, 0.1 sqrt2, 0.3 sqrt2, 0.1 sqrt2, so
  //   rmse   = sqrt2 * sqrt((0.09 + 0.01) / 2) = sqrt(0.1)   = 0.316227766...
  //   mean   = sqrt2 * 0.2                                   = 0.282842712...
  //   median = (0.1 sqrt2 + 0.3 sqrt2) / 2 (even count)      = 0.282842712...
  //   std    = sqrt2 * 0.1 (each error is 0.1 sqrt2 from the mean) = 0.141421356...
  //   min    = 0.1 sqrt2,  max = 0.3 sqrt2.
  const double s[4] = {1.3, 0.9, 1.3, 0.9};
  const Eigen::Vector3d corners[4] = {{1, 1, 0}, {-1, 1, 0}, {-1, -1, 0}, {1, -1, 0}};
  std::vector<api::StampedPose> gt;
  std::vector<api::StampedPose> local;
  for (int i = 0; i < 4; ++i) {
    gt.push_back(pose_at(1.0 + i, corners[i]));
    local.push_back(pose_at(1.005 + i, s[i] * corners[i]));
  }
  const geometry::SE3 T = some_rigid_transform();
  const AteResult r = evaluate_ate(gt, moved(local, T));

  const double r2 = std::sqrt(2.0);
  ASSERT_EQ(r.pairs.size(), 4u);
  EXPECT_NEAR(r.error_m.rmse, std::sqrt(0.1), 1e-12);
  EXPECT_NEAR(r.error_m.mean, 0.2 * r2, 1e-12);
  EXPECT_NEAR(r.error_m.median, 0.2 * r2, 1e-12);
  EXPECT_NEAR(r.error_m.stddev, 0.1 * r2, 1e-12);
  EXPECT_NEAR(r.error_m.min, 0.1 * r2, 1e-12);
  EXPECT_NEAR(r.error_m.max, 0.3 * r2, 1e-12);
  EXPECT_NEAR(r.pairs[0].error_m, 0.3 * r2, 1e-12);
  EXPECT_NEAR(r.pairs[1].error_m, 0.1 * r2, 1e-12);
  // The alignment is the inverse of the transform the estimate was moved by.
  const geometry::SE3 T_inv = T.inverse();
  EXPECT_DOUBLE_EQ(r.T_gt_est.scale, 1.0);
  EXPECT_LT((r.T_gt_est.rotation.matrix() - T_inv.rotation()).norm(), 1e-12);
  EXPECT_LT((r.T_gt_est.translation - T_inv.translation()).norm(), 1e-12);
}

TEST(AteTest, RigidlyMovedTrajectoryHasZeroAte) {
  const auto gt = helix(600);
  const AteResult r = evaluate_ate(gt, moved(gt, some_rigid_transform()));
  EXPECT_EQ(r.pairs.size(), 600u);
  EXPECT_LT(r.error_m.rmse, 1e-9);
  EXPECT_LT(r.error_m.max, 1e-9);
}

TEST(AteTest, RigidlyMovedRealTrajectoryHasZeroAte) {
  if (!std::filesystem::exists(kFr1Xyz)) GTEST_SKIP() << "shared data absent: " << kFr1Xyz;
  const auto gt = io::read_tum_trajectory(kFr1Xyz);
  const AteResult r = evaluate_ate(gt, moved(gt, some_rigid_transform()));
  EXPECT_EQ(r.pairs.size(), gt.size());
  EXPECT_LT(r.error_m.rmse, 1e-9);
  EXPECT_LT(r.error_m.max, 1e-9);
}

TEST(AteTest, AlternatingNoiseOnAFullCircleGivesItsExactRmse) {
  // Ground truth: N = 240 (even) poses evenly spaced on a full circle. Noise: +d, -d, +d, ...
  // along one fixed direction u. The noise has zero mean, and its cross-covariance with the
  // ground truth, d * sum_i (-1)^i g_i u^T, vanishes too (sum_i (-1)^i e^(2 pi i k / N) = 0 for
  // even N), so the alignment cannot absorb any of it: every error is exactly d, RMSE = d, std 0.
  const int n = 240;
  const double d = 0.0173;
  const Eigen::Vector3d u = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  std::vector<api::StampedPose> gt;
  std::vector<api::StampedPose> noisy;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * std::numbers::pi * i / n;
    const Eigen::Vector3d p(3.0 * std::cos(a), 3.0 * std::sin(a), 0.7);
    gt.push_back(pose_at(10.0 + 0.05 * i, p));
    noisy.push_back(pose_at(10.0 + 0.05 * i, p + (i % 2 == 0 ? d : -d) * u));
  }
  const AteResult r = evaluate_ate(gt, moved(noisy, some_rigid_transform()));
  EXPECT_NEAR(r.error_m.rmse, d, 1e-12);
  EXPECT_NEAR(r.error_m.mean, d, 1e-12);
  EXPECT_NEAR(r.error_m.min, d, 1e-12);
  EXPECT_NEAR(r.error_m.max, d, 1e-12);
  EXPECT_NEAR(r.error_m.stddev, 0.0, 1e-9);
}

TEST(AteTest, GaussianNoiseGivesTheExpectedRmseWithinItsSamplingSpread) {
  // Isotropic noise of sigma per axis on N poses. SE3 alignment absorbs 6 of the 3N degrees of
  // freedom, so E[sum |e|^2] = sigma^2 (3N - 6) and RMSE ~ sigma sqrt(3 - 6/N). Its relative
  // sampling spread is about sqrt(1 / (6N)) = 0.53% for N = 6000; the bound is 5 of those.
  const int n = 6000;
  const double sigma = 0.01;
  const auto gt = helix(n);
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, sigma);
  auto noisy = gt;
  for (auto& p : noisy) p.p += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  const AteResult r = evaluate_ate(gt, moved(noisy, some_rigid_transform()));
  const double expected = sigma * std::sqrt(3.0 - 6.0 / n);
  EXPECT_NEAR(r.error_m.rmse / expected, 1.0, 5.0 * std::sqrt(1.0 / (6.0 * n)));
}

TEST(AteTest, ScaleOptionMultipliesTheEstimateBeforeAlignment) {
  // An estimate at half size: wrong at scale 1, exact at scale 2.
  const auto gt = helix(300);
  auto half = gt;
  for (auto& p : half) p.p *= 0.5;
  half = moved(half, some_rigid_transform());
  EXPECT_GT(evaluate_ate(gt, half).error_m.rmse, 0.1);
  AteOptions o;
  o.scale = 2.0;
  EXPECT_LT(evaluate_ate(gt, half, o).error_m.rmse, 1e-9);
}

TEST(AteTest, Sim3AlignmentEstimatesTheScale) {
  const auto gt = helix(300);
  auto half = gt;
  for (auto& p : half) p.p *= 0.5;
  AteOptions o;
  o.align = AlignmentKind::kSim3;
  const AteResult r = evaluate_ate(gt, moved(half, some_rigid_transform()), o);
  EXPECT_NEAR(r.T_gt_est.scale, 2.0, 1e-9);
  EXPECT_LT(r.error_m.rmse, 1e-9);
}

TEST(AteTest, NoAlignmentMeasuresTheEstimateAsItIs) {
  // Shifted by (0.3, 0.4, 0): 0.5 m everywhere without alignment, 0 with it.
  const auto gt = helix(100);
  auto shifted = gt;
  for (auto& p : shifted) p.p += Eigen::Vector3d(0.3, 0.4, 0.0);
  AteOptions o;
  o.align = AlignmentKind::kNone;
  const AteResult r = evaluate_ate(gt, shifted, o);
  EXPECT_NEAR(r.error_m.rmse, 0.5, 1e-12);
  EXPECT_NEAR(r.error_m.min, 0.5, 1e-12);
  EXPECT_LT(evaluate_ate(gt, shifted).error_m.rmse, 1e-12);
}

TEST(AteTest, TimeOffsetAndMaxDifferenceControlTheAssociation) {
  // The estimate's stamps are 0.25 s early: only --offset 0.25 associates them all.
  const auto gt = helix(200);
  auto early = gt;
  for (auto& p : early) p.t = api::Time::from_ns(p.t.ns() - 250'000'000);
  AteOptions o;
  o.offset_s = 0.25;
  const AteResult r = evaluate_ate(gt, early, o);
  EXPECT_EQ(r.pairs.size(), 200u);
  EXPECT_LT(r.error_m.rmse, 1e-12);
  // Without the offset, 0.25 s = 7.5 frames at 30 Hz: each shifted stamp is 16.7 ms from a
  // ground-truth stamp, so 0.02 s pairs the wrong poses and 0.01 s pairs none.
  EXPECT_GT(evaluate_ate(gt, early).error_m.rmse, 0.01);
  o = {};
  o.max_difference_s = 0.01;
  EXPECT_THROW(evaluate_ate(gt, early, o), EvalError);
}

TEST(AteTest, FewerThanThreePairsIsAnErrorThatNamesTheTimeRanges) {
  const auto gt = helix(100, 100.0);
  const auto later = helix(100, 500.0);
  try {
    evaluate_ate(gt, later);
    FAIL() << "expected EvalError";
  } catch (const EvalError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("only 0 pose pairs"), std::string::npos) << what;
    EXPECT_NE(what.find("[100.000, 103.300] s"), std::string::npos) << what;
    EXPECT_NE(what.find("[500.000, 503.300] s"), std::string::npos) << what;
  }
  const std::vector<api::StampedPose> two(gt.begin(), gt.begin() + 2);
  EXPECT_THROW(evaluate_ate(gt, two), EvalError);
  EXPECT_THROW(evaluate_ate(gt, {}), EvalError);
}

TEST(AteTest, AStationaryEstimateCannotBeAligned) {
  const auto gt = helix(50);
  auto still = gt;
  for (auto& p : still) p.p = Eigen::Vector3d(1, 2, 3);
  EXPECT_THROW(evaluate_ate(gt, still), EvalError);
}

TEST(AteTest, InvalidOptionsAreErrors) {
  const auto gt = helix(50);
  AteOptions o;
  o.scale = 0.0;
  EXPECT_THROW(evaluate_ate(gt, gt, o), EvalError);
  o.scale = std::nan("");
  EXPECT_THROW(evaluate_ate(gt, gt, o), EvalError);
  o = {};
  o.max_difference_s = -1;
  EXPECT_THROW(evaluate_ate(gt, gt, o), EvalError);
}

}  // namespace
}  // namespace slam::eval
