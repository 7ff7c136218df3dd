#include "slam/geometry/camera.hpp"

#include <gtest/gtest.h>

#include "numeric_diff.hpp"

namespace slam::geometry {
namespace {

// TUM freiburg1 (strong distortion) and EuRoC cam0 (4 coefficients).
api::CameraIntrinsics fr1() {
  return {640, 480, 517.3, 516.5, 318.6, 255.3, {0.2624, -0.9531, -0.0054, 0.0026, 1.1633}};
}
api::CameraIntrinsics euroc() {
  return {752, 480, 458.654, 457.296, 367.215, 248.375, {-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05}};
}

TEST(CameraTest, ProjectsWithoutDistortionAsThePinholeModel) {
  const PinholeCamera cam({640, 480, 500.0, 510.0, 320.0, 240.0, {}});
  const auto uv = cam.project(Eigen::Vector3d(0.2, -0.1, 2.0));
  ASSERT_TRUE(uv);
  EXPECT_NEAR(uv->x(), 320.0 + 500.0 * 0.1, 1e-12);
  EXPECT_NEAR(uv->y(), 240.0 - 510.0 * 0.05, 1e-12);
  EXPECT_FALSE(cam.project(Eigen::Vector3d(0, 0, -1)));
  EXPECT_FALSE(cam.project(Eigen::Vector3d(0, 0, 0)));
}

TEST(CameraTest, UnprojectInvertsProjectAcrossTheImage) {
  for (const auto& intr : {fr1(), euroc()}) {
    const PinholeCamera cam(intr);
    for (double u = 0; u < intr.width; u += 37.0) {
      for (double v = 0; v < intr.height; v += 29.0) {
        const Eigen::Vector3d p = cam.unproject({u, v}, 1.7);
        EXPECT_NEAR(p.z(), 1.7, 1e-12);
        const auto uv = cam.project(p);
        ASSERT_TRUE(uv);
        EXPECT_LT((*uv - Eigen::Vector2d(u, v)).norm(), 1e-8) << u << "," << v;
      }
    }
  }
}

TEST(CameraTest, MatchesOpenCvDistortionFormula) {
  // Hand-evaluated plumb bob at one normalized point.
  const PinholeCamera cam(fr1());
  const double x = 0.3, y = -0.2, r2 = x * x + y * y;
  const double k1 = 0.2624, k2 = -0.9531, p1 = -0.0054, p2 = 0.0026, k3 = 1.1633;
  const double radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
  const Eigen::Vector2d expected(x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                                 y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y);
  EXPECT_LT((cam.distort({x, y}) - expected).norm(), 1e-15);
}

TEST(CameraTest, ProjectionJacobianMatchesNumericDerivative) {
  for (const auto& intr : {fr1(), euroc()}) {
    const PinholeCamera cam(intr);
    for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.1, 0.2, 1.5), Eigen::Vector3d(-0.6, 0.4, 2.0),
                                    Eigen::Vector3d(0.0, 0.0, 0.7)}) {
      Eigen::Matrix<double, 2, 3> J;
      ASSERT_TRUE(cam.project(p, &J));
      const auto f = [&](const Eigen::Vector3d& d) { return *cam.project(p + d); };
      EXPECT_LT((testing::numeric_jacobian<2, 3>(f) - J).norm(), 1e-5);
    }
  }
}

TEST(CameraTest, RejectsBadIntrinsics) {
  EXPECT_THROW(PinholeCamera({640, 480, 0.0, 500.0, 320, 240, {}}), std::invalid_argument);
  EXPECT_THROW(PinholeCamera({0, 480, 500.0, 500.0, 320, 240, {}}), std::invalid_argument);
  EXPECT_THROW(PinholeCamera({640, 480, 500.0, 500.0, 320, 240, {0.1, 0.2}}), std::invalid_argument);
}

TEST(CameraTest, InImageHonorsBorder) {
  const PinholeCamera cam({640, 480, 500.0, 500.0, 320, 240, {}});
  EXPECT_TRUE(cam.in_image({0, 0}));
  EXPECT_FALSE(cam.in_image({0, 0}, 1.0));
  EXPECT_TRUE(cam.in_image({639, 479}));
  EXPECT_FALSE(cam.in_image({639.5, 10}));
}

}  // namespace
}  // namespace slam::geometry
