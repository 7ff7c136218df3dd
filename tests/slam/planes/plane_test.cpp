#include "slam/planes/plane.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

namespace slam::planes {
namespace {

// N points uniformly on a w x h rectangle of the plane through c with normal n, with Gaussian
// noise sigma along n.
Eigen::Matrix3Xd noisy_patch(const Eigen::Vector3d& n, const Eigen::Vector3d& c, double w,
                             double h, int count, double sigma, std::mt19937& rng) {
  const Eigen::Matrix<double, 3, 2> B = tangent_basis(n);
  std::uniform_real_distribution<double> U(-0.5, 0.5);
  std::normal_distribution<double> G(0.0, sigma);
  Eigen::Matrix3Xd P(3, count);
  for (int i = 0; i < count; ++i)
    P.col(i) = c + B.col(0) * (w * U(rng)) + B.col(1) * (h * U(rng)) + n * G(rng);
  return P;
}

geometry::SE3 random_pose(std::mt19937& rng) {
  std::normal_distribution<double> G(0.0, 1.0);
  return geometry::SE3(geometry::SO3::exp(Eigen::Vector3d(G(rng), G(rng), G(rng))),
                       Eigen::Vector3d(G(rng), G(rng), G(rng)));
}

TEST(FitPlane, RecoversPlaneOrientedTowardViewpoint) {
  std::mt19937 rng(3);
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.9, -0.3).normalized();
  const Eigen::Vector3d c(0.4, 1.0, 2.5);
  const Plane p = fit_plane(noisy_patch(n, c, 1.0, 0.6, 2000, 0.002, rng), 0.002);
  ASSERT_EQ(p.inlier_count, 2000);
  // The origin is on the side of -n... pick the orientation with n . (0 - c) > 0.
  const Eigen::Vector3d n_toward = n.dot(-c) > 0.0 ? n : Eigen::Vector3d(-n);
  EXPECT_LT(std::acos(std::min(1.0, p.normal.dot(n_toward))), 0.2 * M_PI / 180.0);
  EXPECT_NEAR(p.d_m, -n_toward.dot(c), 1e-3);
  EXPECT_GT(p.d_m, 0.0);
  EXPECT_NEAR(std::sqrt(p.fit_mse_m2), 0.002, 2e-4);
  // A 1.0 x 0.6 uniform rectangle: half-extents 0.5 and 0.3.
  EXPECT_NEAR(p.half_extent_m(0), 0.5, 0.02);
  EXPECT_NEAR(p.half_extent_m(1), 0.3, 0.02);
  EXPECT_NEAR(p.axes.col(0).dot(p.normal), 0.0, 1e-12);
  EXPECT_NEAR(p.axes.col(1).dot(p.normal), 0.0, 1e-12);
}

TEST(FitPlane, DegenerateInputGivesEmptyPlane) {
  Eigen::Matrix3Xd two(3, 2);
  two << 0, 1, 0, 0, 1, 1;
  EXPECT_EQ(fit_plane(two).inlier_count, 0);
  Eigen::Matrix3Xd line(3, 5);
  for (int i = 0; i < 5; ++i) line.col(i) = Eigen::Vector3d(i, 2.0 * i, 1.0);
  EXPECT_EQ(fit_plane(line).inlier_count, 0);
}

TEST(PlaneCovariance, MatchesMonteCarloSpread) {
  // The predicted covariance of (theta, d) agrees with the spread of repeated fits around the
  // true plane.
  const Eigen::Vector3d n0 = Eigen::Vector3d(0.1, -0.3, -1.0).normalized();
  const Eigen::Vector3d c(0.3, 0.2, 2.0);
  const Eigen::Vector3d n = n0.dot(-c) > 0.0 ? n0 : Eigen::Vector3d(-n0);  // toward the origin
  const double d_true = -n.dot(c);
  const double sigma = 0.004;
  std::mt19937 rng(11);
  const Plane first = fit_plane(noisy_patch(n, c, 1.2, 0.8, 400, sigma, rng), sigma);
  const Eigen::Matrix<double, 3, 2> B = tangent_basis(n);
  const int trials = 1000;
  Eigen::Matrix3d emp = Eigen::Matrix3d::Zero();
  for (int t = 0; t < trials; ++t) {
    const Plane p = fit_plane(noisy_patch(n, c, 1.2, 0.8, 400, sigma, rng), sigma);
    Eigen::Vector3d e;
    e.head<2>() = B.transpose() * (p.normal - n);
    e(2) = p.d_m - d_true;
    emp += e * e.transpose();
  }
  emp /= trials;
  const Eigen::Matrix3d pred = covariance_minimal(first);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(emp(k, k) / pred(k, k), 1.0, 0.2) << "k=" << k;
  // Correlation of the normal's tilt with d (the centroid is off the origin's foot point).
  for (int k = 0; k < 2; ++k) {
    const double corr_emp = emp(k, 2) / std::sqrt(emp(k, k) * emp(2, 2));
    const double corr_pred = pred(k, 2) / std::sqrt(pred(k, k) * pred(2, 2));
    EXPECT_NEAR(corr_emp, corr_pred, 0.15) << "k=" << k;
  }
}

TEST(PlaneCovariance, ShrinksWithMoreInliers) {
  const Eigen::Vector3d n = Eigen::Vector3d(0.0, -1.0, -0.2).normalized();
  const Eigen::Vector3d c(0.0, 0.5, 1.5);
  std::mt19937 rng(5);
  const Plane few = fit_plane(noisy_patch(n, c, 0.5, 0.5, 200, 0.003, rng), 0.003);
  const Plane many = fit_plane(noisy_patch(n, c, 0.5, 0.5, 3200, 0.003, rng), 0.003);
  // 16x the points: about 1/16 the variance, certainly less than half.
  EXPECT_LT(many.covariance.trace(), 0.5 * few.covariance.trace());
  EXPECT_LT(covariance_minimal(many).determinant(), covariance_minimal(few).determinant());
}

TEST(PlaneCovariance, InformationIsInverseOfMinimalCovariance) {
  std::mt19937 rng(2);
  const Plane p = fit_plane(
      noisy_patch(Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(0, 0, 2), 1, 1, 500, 0.002, rng),
      0.002);
  const Eigen::Matrix3d I = information_minimal(p) * covariance_minimal(p);
  EXPECT_TRUE(I.isApprox(Eigen::Matrix3d::Identity(), 1e-6)) << I;
  // The 4x4 covariance has the normal's radial direction in its null space.
  Eigen::Vector4d radial;
  radial << p.normal, 0.0;
  EXPECT_LT((p.covariance * radial).norm(), 1e-12 * p.covariance.norm() + 1e-18);
}

TEST(TransformPlane, PointsStayOnThePlane) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    const geometry::SE3 T_a_b = random_pose(rng);
    const Eigen::Matrix3Xd pts_b = noisy_patch(Eigen::Vector3d(0.3, 0.4, -0.8).normalized(),
                                               Eigen::Vector3d(0.1, 0.2, 1.8), 1, 1, 50, 0.0, rng);
    const Plane pb = fit_plane(pts_b, 0.001);
    const Plane pa = transform_plane(T_a_b, pb);
    EXPECT_NEAR(pa.normal.norm(), 1.0, 1e-12);
    for (int i = 0; i < pts_b.cols(); ++i)
      EXPECT_NEAR(pa.signed_distance(T_a_b * Eigen::Vector3d(pts_b.col(i))), 0.0, 1e-9);
    EXPECT_NEAR((pa.centroid_m - T_a_b * pb.centroid_m).norm(), 0.0, 1e-12);
    // Round trip.
    const Plane back = transform_plane(T_a_b.inverse(), pa);
    EXPECT_NEAR((back.normal - pb.normal).norm(), 0.0, 1e-12);
    EXPECT_NEAR(back.d_m, pb.d_m, 1e-12);
    EXPECT_TRUE(back.covariance.isApprox(pb.covariance, 1e-9));
  }
}

TEST(TransformPlane, CovarianceJacobianMatchesNumericDifferentiation) {
  // transform_plane propagates the covariance with J = d(n_a, d_a) / d(n_b, d_b); compare J with
  // central differences of the transformation itself.
  std::mt19937 rng(9);
  const geometry::SE3 T_a_b = random_pose(rng);
  Plane pb;
  pb.normal = Eigen::Vector3d(0.2, -0.5, -0.8).normalized();
  pb.d_m = 1.7;
  Eigen::Matrix4d Jnum;
  const double h = 1e-6;
  for (int k = 0; k < 4; ++k) {
    Plane plus = pb, minus = pb;
    if (k < 3) {
      plus.normal(k) += h;
      minus.normal(k) -= h;
    } else {
      plus.d_m += h;
      minus.d_m -= h;
    }
    const Plane ap = transform_plane(T_a_b, plus), am = transform_plane(T_a_b, minus);
    Eigen::Vector4d diff;
    diff << ap.normal - am.normal, ap.d_m - am.d_m;
    Jnum.col(k) = diff / (2.0 * h);
  }
  // A covariance with every entry set exposes J * C * J^T fully.
  Eigen::Matrix4d A = Eigen::Matrix4d::Random();
  pb.covariance = A * A.transpose();
  const Plane pa = transform_plane(T_a_b, pb);
  const Eigen::Matrix4d expected = Jnum * pb.covariance * Jnum.transpose();
  EXPECT_TRUE(pa.covariance.isApprox(expected, 1e-7)) << pa.covariance << "\n" << expected;
}

TEST(PlaneMatching, AngleAndOffsetDistances) {
  Plane a, b;
  a.normal = Eigen::Vector3d(0, 0, -1);
  a.d_m = 2.0;
  b.normal = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()) * a.normal;
  b.d_m = 2.05;
  EXPECT_NEAR(normal_angle_rad(a, b), 0.1, 1e-12);
  EXPECT_NEAR(offset_distance_m(a, b), 0.05, 1e-12);
  Plane flipped = b;
  flipped.normal = -b.normal;
  flipped.d_m = -b.d_m;  // the same plane, opposite orientation
  EXPECT_NEAR(normal_angle_rad(a, flipped), M_PI - 0.1, 1e-12);
  EXPECT_NEAR(normal_angle_rad(a, flipped, /*ignore_sign=*/true), 0.1, 1e-12);
  EXPECT_NEAR(offset_distance_m(a, flipped), 0.05, 1e-12);
  // Tiny angles are resolved (atan2, not acos).
  Plane c = a;
  c.normal = Eigen::AngleAxisd(1e-7, Eigen::Vector3d::UnitY()) * a.normal;
  EXPECT_NEAR(normal_angle_rad(a, c), 1e-7, 1e-12);
  // Centroid distance: centroids 3 cm off each other's plane.
  a.centroid_m = Eigen::Vector3d(0, 0, 2.0);
  Plane d = a;
  d.d_m = 2.03;
  d.centroid_m = Eigen::Vector3d(0.5, 0, 2.03);
  EXPECT_NEAR(centroid_distance_m(a, d), 0.03, 1e-12);
}

TEST(PlaneMatching, ExtentsOverlap) {
  Plane a;
  a.normal = Eigen::Vector3d(0, 0, -1);
  a.d_m = 2.0;
  a.centroid_m = Eigen::Vector3d(0, 0, 2);
  a.axes.col(0) = Eigen::Vector3d::UnitX();
  a.axes.col(1) = Eigen::Vector3d::UnitY();
  a.half_extent_m = Eigen::Vector2d(0.5, 0.2);
  Plane b = a;
  b.centroid_m = Eigen::Vector3d(0.9, 0.0, 2.01);  // x-gap: 0.9 - 0.5 - 0.5 < 0: overlap
  EXPECT_TRUE(extents_overlap(a, b));
  b.centroid_m = Eigen::Vector3d(1.1, 0.0, 2.0);  // 0.1 m gap
  EXPECT_FALSE(extents_overlap(a, b));
  EXPECT_TRUE(extents_overlap(a, b, 0.06));  // grown by 6 cm each side
  EXPECT_FALSE(extents_overlap(a, b, 0.04));
  // Rotated by 90 degrees in plane: b's long side along y, centroid beside a along y.
  b.axes.col(0) = Eigen::Vector3d::UnitY();
  b.axes.col(1) = -Eigen::Vector3d::UnitX();
  b.centroid_m = Eigen::Vector3d(0.0, 0.65, 2.0);  // b spans y in [0.15, 1.15]: overlaps a
  EXPECT_TRUE(extents_overlap(a, b));
  b.centroid_m = Eigen::Vector3d(0.0, 0.75, 2.0);  // y in [0.25, 1.25]: a ends at 0.2
  EXPECT_FALSE(extents_overlap(a, b));
  // A diagonal rectangle whose bounding boxes overlap but the shapes do not (needs b's axes).
  Plane c = a;
  c.half_extent_m = Eigen::Vector2d(0.5, 0.02);
  c.axes.col(0) = Eigen::Vector3d(1, 1, 0).normalized();
  c.axes.col(1) = Eigen::Vector3d(-1, 1, 0).normalized();
  c.centroid_m = Eigen::Vector3d(0.75, -0.45, 2.0);
  EXPECT_FALSE(extents_overlap(a, c));
  EXPECT_EQ(extents_overlap(a, c), extents_overlap(c, a));
}

TEST(TangentBasis, IsOrthonormalAndOrthogonalToNormal) {
  std::mt19937 rng(1);
  std::normal_distribution<double> G(0.0, 1.0);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d n = Eigen::Vector3d(G(rng), G(rng), G(rng)).normalized();
    const Eigen::Matrix<double, 3, 2> B = tangent_basis(n);
    EXPECT_TRUE((B.transpose() * B).isApprox(Eigen::Matrix2d::Identity(), 1e-12));
    EXPECT_LT((B.transpose() * n).norm(), 1e-12);
    EXPECT_NEAR(B.col(0).cross(B.col(1)).dot(n), 1.0, 1e-12);
  }
}

}  // namespace
}  // namespace slam::planes
