#include "slam/geometry/se3.hpp"

#include <gtest/gtest.h>

#include <random>

#include "numeric_diff.hpp"

namespace slam::geometry {
namespace {

using testing::numeric_jacobian;

std::vector<Vector6d> sample_twists() {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Vector6d> out;
  out.push_back(Vector6d::Zero());
  Vector6d tiny;
  tiny << 1e-3, -2e-3, 0.5, 1e-9, 0, 2e-9;
  out.push_back(tiny);
  for (int i = 0; i < 20; ++i) {
    Vector6d xi;
    for (int k = 0; k < 6; ++k) xi[k] = 2.0 * u(rng);
    xi.tail<3>() = xi.tail<3>().normalized() * std::abs(u(rng)) * 3.0;
    out.push_back(xi);
  }
  return out;
}

TEST(SE3Test, ExpLogRoundTrip) {
  for (const auto& xi : sample_twists()) {
    EXPECT_LT((SE3::exp(xi).log() - xi).norm(), 1e-9) << xi.transpose();
  }
}

TEST(SE3Test, ExpMatchesMatrixExponentialSeries) {
  for (const auto& xi : sample_twists()) {
    Eigen::Matrix4d X = Eigen::Matrix4d::Zero();
    X.topLeftCorner<3, 3>() = hat(xi.tail<3>());
    X.topRightCorner<3, 1>() = xi.head<3>();
    Eigen::Matrix4d sum = Eigen::Matrix4d::Identity(), term = Eigen::Matrix4d::Identity();
    for (int k = 1; k < 40; ++k) {
      term = term * X / k;
      sum += term;
    }
    EXPECT_LT((SE3::exp(xi).matrix() - sum).norm(), 1e-10) << xi.transpose();
  }
}

TEST(SE3Test, ComposeInverseAndAct) {
  const auto twists = sample_twists();
  const SE3 a = SE3::exp(twists[3]), b = SE3::exp(twists[4]);
  EXPECT_TRUE((a * b).matrix().isApprox(a.matrix() * b.matrix(), 1e-12));
  EXPECT_TRUE((a * a.inverse()).matrix().isApprox(Eigen::Matrix4d::Identity(), 1e-12));
  const Eigen::Vector3d p(1, -2, 3);
  EXPECT_TRUE((a * p).isApprox((a.matrix() * p.homogeneous()).head<3>(), 1e-12));
  EXPECT_TRUE(SE3::from_matrix(a.matrix()).matrix().isApprox(a.matrix(), 1e-12));
}

TEST(SE3Test, AdjointConjugatesTwists) {
  const auto twists = sample_twists();
  const SE3 T = SE3::exp(twists[5]);
  for (const auto& xi : twists) {
    const SE3 lhs = T * SE3::exp(xi) * T.inverse();
    const SE3 rhs = SE3::exp(T.adjoint() * xi);
    EXPECT_TRUE(lhs.matrix().isApprox(rhs.matrix(), 1e-9));
  }
}

TEST(SE3Test, ActionJacobiansMatchNumericDerivatives) {
  const auto twists = sample_twists();
  const Eigen::Vector3d p(0.3, -0.7, 2.5);
  for (const auto& xi : twists) {
    const SE3 T = SE3::exp(xi);
    const auto fr = [&](const Vector6d& d) { return Eigen::Vector3d(T * SE3::exp(d) * p); };
    const auto fl = [&](const Vector6d& d) { return Eigen::Vector3d(SE3::exp(d) * T * p); };
    EXPECT_LT((numeric_jacobian<3, 6>(fr) - T.action_jacobian_right(p)).norm(), 1e-7);
    EXPECT_LT((numeric_jacobian<3, 6>(fl) - T.action_jacobian_left(p)).norm(), 1e-7);
  }
}

TEST(SE3Test, Sim3AppliesScaleRotationTranslation) {
  Sim3 S;
  S.scale = 2.0;
  S.rotation = SO3::exp(Eigen::Vector3d(0, 0, M_PI / 2));
  S.translation = Eigen::Vector3d(1, 0, 0);
  EXPECT_TRUE((S * Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d(1, 2, 0)));
}

}  // namespace
}  // namespace slam::geometry
