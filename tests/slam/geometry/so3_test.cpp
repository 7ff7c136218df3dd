#include "slam/geometry/so3.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "numeric_diff.hpp"

namespace slam::geometry {
namespace {

using testing::numeric_jacobian;

std::vector<Eigen::Vector3d> sample_rotation_vectors() {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> out = {Eigen::Vector3d::Zero(), Eigen::Vector3d(1e-9, -2e-9, 0),
                                      Eigen::Vector3d(1e-5, 0, 0), Eigen::Vector3d(0, 0, 3.1),
                                      Eigen::Vector3d(0, M_PI - 1e-7, 0)};
  for (int i = 0; i < 20; ++i) {
    Eigen::Vector3d axis(u(rng), u(rng), u(rng));
    out.push_back(axis.normalized() * (M_PI * 0.999) * std::abs(u(rng)));
  }
  return out;
}

TEST(SO3Test, HatIsTheCrossProductAndVeeItsInverse) {
  const Eigen::Vector3d w(0.1, -2.0, 3.0), v(4.0, 5.0, -6.0);
  EXPECT_TRUE((hat(w) * v).isApprox(w.cross(v)));
  EXPECT_TRUE(vee(hat(w)).isApprox(w));
}

TEST(SO3Test, ExpLogRoundTrip) {
  for (const auto& phi : sample_rotation_vectors()) {
    const Eigen::Vector3d back = SO3::exp(phi).log();
    EXPECT_LT((back - phi).norm(), 1e-9 + 1e-7 * phi.norm()) << phi.transpose();
  }
}

TEST(SO3Test, ExpMatchesRodriguesFormula) {
  for (const auto& phi : sample_rotation_vectors()) {
    if (phi.norm() < 1e-3) continue;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(phi.norm(), phi.normalized()).toRotationMatrix();
    EXPECT_TRUE(SO3::exp(phi).matrix().isApprox(R, 1e-12));
  }
}

TEST(SO3Test, LogOfRotationByPiHasNormPi) {
  const SO3 R = SO3::exp(Eigen::Vector3d(0, 0, M_PI));
  EXPECT_NEAR(R.log().norm(), M_PI, 1e-12);
}

TEST(SO3Test, FromMatrixProjectsOntoTheGroup) {
  const SO3 R = SO3::exp(Eigen::Vector3d(0.3, -0.2, 0.9));
  Eigen::Matrix3d noisy = R.matrix();
  noisy(0, 1) += 1e-4;
  const SO3 back = SO3::from_matrix(noisy);
  EXPECT_LT((back.matrix() - R.matrix()).norm(), 1e-4);
  EXPECT_NEAR(back.matrix().determinant(), 1.0, 1e-12);
}

TEST(SO3Test, GroupOperations) {
  const SO3 a = SO3::exp(Eigen::Vector3d(0.1, 0.2, 0.3));
  const SO3 b = SO3::exp(Eigen::Vector3d(-0.5, 0.4, 0.1));
  EXPECT_TRUE((a * b).matrix().isApprox(a.matrix() * b.matrix()));
  EXPECT_TRUE((a * a.inverse()).matrix().isApprox(Eigen::Matrix3d::Identity()));
  const Eigen::Vector3d v(1, 2, 3);
  EXPECT_TRUE((a * v).isApprox(a.matrix() * v));
  // Adjoint: R exp(phi) R^-1 = exp(Ad phi)
  const Eigen::Vector3d phi(0.2, -0.1, 0.05);
  EXPECT_TRUE((a * SO3::exp(phi) * a.inverse()).matrix().isApprox(SO3::exp(a.adjoint() * phi).matrix()));
}

TEST(SO3Test, RightJacobianMatchesNumericDerivative) {
  for (const auto& phi : sample_rotation_vectors()) {
    if (phi.norm() > 3.0) continue;  // log is not smooth at pi
    // d/dd log(exp(phi)^-1 exp(phi + d)) = Jr(phi)
    const auto f = [&](const Eigen::Vector3d& d) {
      return (SO3::exp(phi).inverse() * SO3::exp(phi + d)).log();
    };
    const Eigen::Matrix3d J = numeric_jacobian<3, 3>(f);
    EXPECT_LT((J - SO3::right_jacobian(phi)).norm(), 1e-7) << phi.transpose();
  }
}

TEST(SO3Test, LeftJacobianMatchesNumericDerivative) {
  for (const auto& phi : sample_rotation_vectors()) {
    if (phi.norm() > 3.0) continue;
    const auto f = [&](const Eigen::Vector3d& d) {
      return (SO3::exp(phi + d) * SO3::exp(phi).inverse()).log();
    };
    const Eigen::Matrix3d J = numeric_jacobian<3, 3>(f);
    EXPECT_LT((J - SO3::left_jacobian(phi)).norm(), 1e-7) << phi.transpose();
  }
}

TEST(SO3Test, InverseJacobiansMatchNumericDerivativeOfLog) {
  for (const auto& phi : sample_rotation_vectors()) {
    if (phi.norm() > 3.0) continue;
    const SO3 R = SO3::exp(phi);
    const auto fr = [&](const Eigen::Vector3d& d) { return (R * SO3::exp(d)).log(); };
    const auto fl = [&](const Eigen::Vector3d& d) { return (SO3::exp(d) * R).log(); };
    EXPECT_LT((numeric_jacobian<3, 3>(fr) - SO3::right_jacobian_inverse(phi)).norm(), 1e-6);
    EXPECT_LT((numeric_jacobian<3, 3>(fl) - SO3::left_jacobian_inverse(phi)).norm(), 1e-6);
    EXPECT_TRUE((SO3::right_jacobian(phi) * SO3::right_jacobian_inverse(phi))
                    .isApprox(Eigen::Matrix3d::Identity(), 1e-9));
  }
}

TEST(SO3Test, RotationPerturbationOfAPoint) {
  // d(R exp(d) p)/dd = -R hat(p): the Jacobian later issues use for reprojection.
  const SO3 R = SO3::exp(Eigen::Vector3d(0.4, -0.3, 1.2));
  const Eigen::Vector3d p(0.5, -1.0, 2.0);
  const auto f = [&](const Eigen::Vector3d& d) { return Eigen::Vector3d(R * SO3::exp(d) * p); };
  EXPECT_LT((numeric_jacobian<3, 3>(f) + R.matrix() * hat(p)).norm(), 1e-8);
}

}  // namespace
}  // namespace slam::geometry
