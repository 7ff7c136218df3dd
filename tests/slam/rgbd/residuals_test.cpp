// Each residual's analytic Jacobian against central differences (fixed seeds). The pose
// Jacobian is checked in the tangent of PoseManifold (the first six columns), the landmark
// Jacobians in the ambient coordinates.

#include "residuals.hpp"

#include <gtest/gtest.h>

#include <random>

#include "slam/geometry/so3.hpp"

namespace slam::rgbd::internal {
namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;

Eigen::Isometry3d random_pose(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 0.3);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = geometry::SO3::exp(Eigen::Vector3d(n(rng), n(rng), n(rng))).matrix();
  T.translation() = Eigen::Vector3d(n(rng), n(rng), n(rng));
  return T;
}

// Residual as a function of the pose block and one landmark block.
template <int R>
Eigen::Matrix<double, R, 1> eval(const ceres::CostFunction& f, const double* pose, const double* landmark) {
  Eigen::Matrix<double, R, 1> r;
  const double* params[2] = {pose, landmark};
  EXPECT_TRUE(f.Evaluate(params, r.data(), nullptr));
  return r;
}

// Checks the 6 tangent columns of the pose Jacobian and (when L > 0) the L landmark columns.
template <int R, int L>
void check_jacobians(const ceres::CostFunction& f, double* pose, double* landmark, double tol) {
  PoseManifold manifold;
  Eigen::Matrix<double, R, 7, Eigen::RowMajor> Jpose;
  double Jl[R * 6] = {};  // row-major R x L
  Eigen::Matrix<double, R, 1> r;
  const double* params[2] = {pose, landmark};
  double* jac[2] = {Jpose.data(), L > 0 ? Jl : nullptr};
  ASSERT_TRUE(f.Evaluate(params, r.data(), jac));
  EXPECT_EQ(Jpose.col(6).norm(), 0.0);
  const double h = 1e-6;
  for (int i = 0; i < 6; ++i) {
    double d[6] = {0, 0, 0, 0, 0, 0};
    double xp[7], xm[7];
    d[i] = h;
    manifold.Plus(pose, d, xp);
    d[i] = -h;
    manifold.Plus(pose, d, xm);
    const Eigen::Matrix<double, R, 1> num = (eval<R>(f, xp, landmark) - eval<R>(f, xm, landmark)) / (2 * h);
    EXPECT_LT((num - Jpose.col(i)).norm(), tol * (1.0 + num.norm())) << "pose column " << i;
  }
  for (int i = 0; i < L; ++i) {
    double lp[6], lm[6];
    for (int k = 0; k < L; ++k) lp[k] = lm[k] = landmark[k];
    lp[i] += h;
    lm[i] -= h;
    const Eigen::Matrix<double, R, 1> num = (eval<R>(f, pose, lp) - eval<R>(f, pose, lm)) / (2 * h);
    Eigen::Matrix<double, R, 1> analytic;
    for (int row = 0; row < R; ++row) analytic[row] = Jl[row * L + i];
    EXPECT_LT((num - analytic).norm(), tol * (1.0 + num.norm())) << "landmark column " << i;
  }
}

const Pinhole kK{615.0, 610.0, 319.5, 239.5};

TEST(PoseManifold, PlusMinusRoundTrip) {
  std::mt19937 rng(1);
  PoseManifold m;
  double x[7], y[7], d[6] = {0.1, -0.2, 0.05, 0.02, -0.3, 0.1}, back[6];
  pose_to_block(random_pose(rng), x);
  m.Plus(x, d, y);
  m.Minus(y, x, back);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(back[i], d[i], 1e-12);
  const Eigen::Isometry3d T = random_pose(rng);
  pose_to_block(T, x);
  EXPECT_TRUE(block_to_pose(x).isApprox(T, 1e-12));
}

TEST(PointResidual, JacobiansMatchNumericDifferentiation) {
  std::mt19937 rng(2);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d T_cw = random_pose(rng);
    // A point 1.5-4 m in front of the camera, expressed in world.
    const Eigen::Vector3d pc(0.5 * n(rng), 0.5 * n(rng), 1.5 + 2.5 * std::abs(n(rng)) / 3.0);
    Eigen::Vector3d pw = T_cw.inverse() * pc;
    double pose[7];
    pose_to_block(T_cw, pose);
    const PointResidual f(kK, Eigen::Vector2d(300 + 10 * n(rng), 200 + 10 * n(rng)), 1.0 / 1.44);
    check_jacobians<2, 3>(f, pose, pw.data(), 1e-6);
  }
}

TEST(PointPoseResidual, EqualsPointResidualWithFixedPoint) {
  std::mt19937 rng(3);
  const Eigen::Isometry3d T_cw = random_pose(rng);
  Eigen::Vector3d pw = T_cw.inverse() * Eigen::Vector3d(0.2, -0.1, 2.0);
  double pose[7];
  pose_to_block(T_cw, pose);
  const PointResidual full(kK, Eigen::Vector2d(310, 230), 1.0);
  const PointPoseResidual only(kK, Eigen::Vector2d(310, 230), 1.0, pw);
  const double* p1[1] = {pose};
  Eigen::Vector2d r1, r2;
  only.Evaluate(p1, r1.data(), nullptr);
  r2 = eval<2>(full, pose, pw.data());
  EXPECT_LT((r1 - r2).norm(), 1e-12);
  check_jacobians<2, 0>(only, pose, nullptr, 1e-6);
}

TEST(PointResidual, ZeroAtTheTrueProjection) {
  const Eigen::Vector3d pw(0.3, -0.2, 2.0);
  double pose[7];
  pose_to_block(Eigen::Isometry3d::Identity(), pose);
  const Eigen::Vector2d uv(kK.fx * 0.15 + kK.cx, kK.fy * -0.1 + kK.cy);
  const PointResidual f(kK, uv, 1.0);
  EXPECT_LT(eval<2>(f, pose, pw.data()).norm(), 1e-12);
}

TEST(RgbdPointResidual, JacobiansMatchNumericDifferentiation) {
  std::mt19937 rng(9);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d T_cw = random_pose(rng);
    const Eigen::Vector3d pc(0.5 * n(rng), 0.5 * n(rng), 2.0 + 0.3 * n(rng));
    Eigen::Vector3d pw = T_cw.inverse() * pc;
    double pose[7];
    pose_to_block(T_cw, pose);
    const RgbdPointResidual f(kK, Eigen::Vector2d(300 + 10 * n(rng), 200 + 10 * n(rng)), 0.7, 2.0, 1.0 / 0.01);
    check_jacobians<3, 3>(f, pose, pw.data(), 1e-6);
    const RgbdPointPoseResidual only(kK, Eigen::Vector2d(310, 230), 0.7, 2.1, 1.0 / 0.01, pw);
    check_jacobians<3, 0>(only, pose, nullptr, 1e-6);
    // The depth row is (z_camera - depth) / sigma.
    const double* params[2] = {pose, pw.data()};
    Eigen::Vector3d r;
    f.Evaluate(params, r.data(), nullptr);
    EXPECT_NEAR(r.z(), (pc.z() - 2.0) / 0.01, 1e-9);
  }
}

TEST(LineResidual, JacobiansMatchNumericDifferentiation) {
  std::mt19937 rng(4);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d T_cw = random_pose(rng);
    const Eigen::Isometry3d T_wc = T_cw.inverse();
    const Eigen::Vector3d s = T_wc * Eigen::Vector3d(-0.5 + 0.1 * n(rng), 0.1 * n(rng), 2.0 + 0.2 * n(rng));
    const Eigen::Vector3d e = T_wc * Eigen::Vector3d(0.5 + 0.1 * n(rng), 0.1 * n(rng), 2.5 + 0.2 * n(rng));
    double ends[6] = {s.x(), s.y(), s.z(), e.x(), e.y(), e.z()};
    const double angle = 0.3 * n(rng);
    const Eigen::Vector3d l(std::sin(angle), std::cos(angle), -(240.0 + 5 * n(rng)));
    double pose[7];
    pose_to_block(T_cw, pose);
    const LineResidual f(kK, l, 1.0 / 1.2);
    check_jacobians<2, 6>(f, pose, ends, 1e-6);
    const LinePoseResidual only(kK, l, 1.0 / 1.2, s, e);
    check_jacobians<2, 0>(only, pose, nullptr, 1e-6);
  }
}

TEST(LineResidual, ZeroWhenTheEndpointsProjectOntoTheLine) {
  // Endpoints on the image row v = cy + fy * 0.1 (y / z = 0.1): line 0 u + 1 v - v0 = 0.
  const Eigen::Vector3d s(-0.5, 0.2, 2.0), e(0.7, 0.3, 3.0);
  double ends[6] = {s.x(), s.y(), s.z(), e.x(), e.y(), e.z()};
  double pose[7];
  pose_to_block(Eigen::Isometry3d::Identity(), pose);
  const LineResidual f(kK, Eigen::Vector3d(0.0, 1.0, -(kK.cy + kK.fy * 0.1)), 1.0);
  EXPECT_LT(eval<2>(f, pose, ends).norm(), 1e-9);
}

TEST(PlaneResidual, JacobiansMatchNumericDifferentiation) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d T_cw = random_pose(rng);
    const Eigen::Vector3d nw = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    double plane[4] = {nw.x(), nw.y(), nw.z(), 1.0 + 0.3 * n(rng)};
    const Eigen::Vector3d no = (T_cw.linear() * nw + 0.05 * Eigen::Vector3d(n(rng), n(rng), n(rng))).normalized();
    Eigen::Matrix3d A = Eigen::Matrix3d::Random();
    const Eigen::Matrix3d info = A * A.transpose() + Eigen::Matrix3d::Identity();
    double pose[7];
    pose_to_block(T_cw, pose);
    const PlaneResidual f(no, 0.8 + 0.1 * n(rng), info);
    check_jacobians<3, 4>(f, pose, plane, 1e-6);
    const PlanePoseResidual only(no, 0.9, info, nw, plane[3]);
    check_jacobians<3, 0>(only, pose, nullptr, 1e-6);
  }
}

TEST(PlaneResidual, ZeroForTheTransformedPlane) {
  std::mt19937 rng(6);
  const Eigen::Isometry3d T_cw = random_pose(rng);
  const Eigen::Vector3d nw = Eigen::Vector3d(0.2, -0.3, 0.9).normalized();
  const double dw = 1.3;
  const Eigen::Vector3d nc = T_cw.linear() * nw;
  const double dc = dw - nc.dot(T_cw.translation());
  // A point on the world plane lies on the camera-frame plane.
  const Eigen::Vector3d pw = -dw * nw + Eigen::Vector3d(0.3, 0.1, 0.0).cross(nw);
  EXPECT_NEAR(nc.dot(T_cw * pw) + dc, 0.0, 1e-12);
  double plane[4] = {nw.x(), nw.y(), nw.z(), dw};
  double pose[7];
  pose_to_block(T_cw, pose);
  const PlaneResidual f(nc, dc, Eigen::Matrix3d::Identity());
  EXPECT_LT(eval<3>(f, pose, plane).norm(), 1e-12);
}

TEST(ManhattanResidual, JacobianMatchesNumericDifferentiation) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Isometry3d T_cw = random_pose(rng);
    const Eigen::Matrix3d R_wm = geometry::SO3::exp(Eigen::Vector3d(n(rng), n(rng), n(rng))).matrix();
    const Eigen::Matrix3d R_cm_obs =
        geometry::SO3::exp(0.1 * Eigen::Vector3d(n(rng), n(rng), n(rng))).matrix() * T_cw.linear() * R_wm;
    double pose[7];
    pose_to_block(T_cw, pose);
    const ManhattanResidual f(R_cm_obs, R_wm, 50.0);
    check_jacobians<3, 0>(f, pose, nullptr, 1e-6);
  }
}

TEST(PosePriorResidual, JacobianMatchesNumericDifferentiationAndIsZeroAtThePrior) {
  std::mt19937 rng(8);
  const Eigen::Isometry3d T0 = random_pose(rng);
  const Eigen::Isometry3d T = random_pose(rng);
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Random();
  const PosePriorResidual f(T0, A * A.transpose() + Eigen::Matrix<double, 6, 6>::Identity());
  double pose[7];
  pose_to_block(T, pose);
  check_jacobians<6, 0>(f, pose, nullptr, 1e-6);
  pose_to_block(T0, pose);
  const double* params[1] = {pose};
  Vec6 r;
  f.Evaluate(params, r.data(), nullptr);
  EXPECT_LT(r.norm(), 1e-12);
}

}  // namespace
}  // namespace slam::rgbd::internal
