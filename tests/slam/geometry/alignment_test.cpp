#include "slam/geometry/alignment.hpp"

#include <gtest/gtest.h>

#include <random>

namespace slam::geometry {
namespace {

Eigen::Matrix3Xd random_points(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  Eigen::Matrix3Xd P(3, n);
  for (int i = 0; i < n; ++i) P.col(i) = Eigen::Vector3d(u(rng), u(rng), u(rng));
  return P;
}

Eigen::Matrix3Xd apply(const Sim3& S, const Eigen::Matrix3Xd& P) {
  Eigen::Matrix3Xd out(3, P.cols());
  for (int i = 0; i < P.cols(); ++i) out.col(i) = S * Eigen::Vector3d(P.col(i));
  return out;
}

TEST(AlignmentTest, RecoversAKnownRigidTransform) {
  const Eigen::Matrix3Xd model = random_points(50, 1);
  Sim3 truth;
  truth.rotation = SO3::exp(Eigen::Vector3d(0.4, -1.1, 2.0));
  truth.translation = Eigen::Vector3d(3.0, -2.0, 0.5);
  const Sim3 found = align_points(model, apply(truth, model), AlignmentKind::kSE3);
  EXPECT_DOUBLE_EQ(found.scale, 1.0);
  EXPECT_LT((found.rotation.matrix() - truth.rotation.matrix()).norm(), 1e-12);
  EXPECT_LT((found.translation - truth.translation).norm(), 1e-12);
}

TEST(AlignmentTest, RecoversAKnownSimilarity) {
  const Eigen::Matrix3Xd model = random_points(30, 2);
  Sim3 truth;
  truth.scale = 0.37;
  truth.rotation = SO3::exp(Eigen::Vector3d(-2.5, 0.3, 0.2));
  truth.translation = Eigen::Vector3d(-1.0, 4.0, 2.0);
  const Sim3 found = align_points(model, apply(truth, model), AlignmentKind::kSim3);
  EXPECT_NEAR(found.scale, 0.37, 1e-12);
  EXPECT_LT((found.rotation.matrix() - truth.rotation.matrix()).norm(), 1e-12);
  EXPECT_LT((found.translation - truth.translation).norm(), 1e-12);
}

TEST(AlignmentTest, NeverReturnsAReflection) {
  // A mirrored point set: the best proper rotation, not the reflection, must come back.
  Eigen::Matrix3Xd model = random_points(20, 3);
  Eigen::Matrix3Xd data = model;
  data.row(2) *= -1.0;
  const Sim3 found = align_points(model, data, AlignmentKind::kSE3);
  EXPECT_NEAR(found.rotation.matrix().determinant(), 1.0, 1e-12);
}

TEST(AlignmentTest, PlanarTrajectoryAlignsWithoutAmbiguity) {
  // Planar robot paths are the common case; SVD must still give a proper rotation.
  Eigen::Matrix3Xd model(3, 40);
  for (int i = 0; i < 40; ++i) model.col(i) = Eigen::Vector3d(std::cos(0.2 * i), std::sin(0.3 * i), 0);
  Sim3 truth;
  truth.rotation = SO3::exp(Eigen::Vector3d(0, 0, 1.0));
  truth.translation = Eigen::Vector3d(1, 2, 0);
  const Sim3 found = align_points(model, apply(truth, model), AlignmentKind::kSE3);
  EXPECT_LT((found.rotation.matrix() - truth.rotation.matrix()).norm(), 1e-10);
}

TEST(AlignmentTest, RejectsTooFewOrDegeneratePoints) {
  EXPECT_THROW(align_points(random_points(2, 4), random_points(2, 5), AlignmentKind::kSE3),
               std::invalid_argument);
  EXPECT_THROW(align_points(random_points(5, 4), random_points(6, 5), AlignmentKind::kSE3),
               std::invalid_argument);
  const Eigen::Matrix3Xd same = Eigen::Matrix3Xd::Ones(3, 5);
  EXPECT_THROW(align_points(same, random_points(5, 6), AlignmentKind::kSim3), std::invalid_argument);
}

}  // namespace
}  // namespace slam::geometry
