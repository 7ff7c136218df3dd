#include "slam/planes/plane.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "plane_fit.hpp"

namespace slam::planes {

namespace internal {

Eigen::Matrix4d hesse_covariance(const Eigen::Vector3d& centroid,
                                 const Eigen::Matrix3d& eigenvectors,
                                 const Eigen::Vector3d& scatter_eigenvalues, double count,
                                 double sigma2) {
  // Normal: perturbation in the plane spanned by the two larger principal directions, variance
  // sigma^2 / lambda_k (lambda_k = eigenvalue of the un-normalized scatter sum). Offset
  // d = -n . c: var(d) = c^T C_nn c + sigma^2 / N, cov(n, d) = -C_nn c.
  Eigen::Matrix3d C_nn = Eigen::Matrix3d::Zero();
  for (int k = 1; k < 3; ++k) {
    const double lambda = std::max(scatter_eigenvalues(k), 1e-18);
    C_nn += (sigma2 / lambda) * eigenvectors.col(k) * eigenvectors.col(k).transpose();
  }
  Eigen::Matrix4d C;
  C.topLeftCorner<3, 3>() = C_nn;
  const Eigen::Vector3d C_nd = -C_nn * centroid;
  C.topRightCorner<3, 1>() = C_nd;
  C.bottomLeftCorner<1, 3>() = C_nd.transpose();
  C(3, 3) = centroid.dot(C_nn * centroid) + sigma2 / std::max(count, 1.0);
  return C;
}

bool plane_from_moments(const Moments& m, double sigma2_floor, const Eigen::Vector3d& viewpoint,
                        Plane* plane) {
  if (m.n < 3.0) return false;
  const Eigen::Vector3d c = m.centroid();
  const Eigen::Matrix3d S = m.centered_scatter();  // sum (p - c)(p - c)^T
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
  if (es.info() != Eigen::Success) return false;
  const Eigen::Vector3d lambda = es.eigenvalues().cwiseMax(0.0);  // ascending
  if (lambda(1) <= 1e-12 * std::max(lambda(2), 1e-300)) return false;  // collinear
  Eigen::Matrix3d V = es.eigenvectors();
  Eigen::Vector3d n = V.col(0).normalized();
  if (n.dot(viewpoint - c) < 0.0) n = -n;
  V.col(0) = n;
  plane->normal = n;
  plane->d_m = -n.dot(c);
  plane->centroid_m = c;
  plane->inlier_count = static_cast<int>(m.n);
  plane->fit_mse_m2 = lambda(0) / m.n;
  plane->axes.col(0) = V.col(2);
  plane->axes.col(1) = n.cross(V.col(2)).normalized();
  plane->half_extent_m = Eigen::Vector2d(std::sqrt(3.0 * lambda(2) / m.n),
                                         std::sqrt(3.0 * lambda(1) / m.n));
  const double sigma2 = std::max(plane->fit_mse_m2, sigma2_floor);
  plane->covariance = hesse_covariance(c, V, lambda, m.n, sigma2);
  return true;
}

}  // namespace internal

Plane transform_plane(const geometry::SE3& T_a_b, const Plane& plane_b) {
  const Eigen::Matrix3d R = T_a_b.rotation();
  const Eigen::Vector3d& t = T_a_b.translation();
  Plane a = plane_b;
  a.normal = R * plane_b.normal;
  a.d_m = plane_b.d_m - a.normal.dot(t);
  a.centroid_m = T_a_b * plane_b.centroid_m;
  a.axes = R * plane_b.axes;
  // (n_a, d_a) = J (n_b, d_b) with J = [R 0; -(R^T t)^T 1].
  Eigen::Matrix4d J = Eigen::Matrix4d::Zero();
  J.topLeftCorner<3, 3>() = R;
  J.bottomLeftCorner<1, 3>() = -(R.transpose() * t).transpose();
  J(3, 3) = 1.0;
  a.covariance = J * plane_b.covariance * J.transpose();
  return a;
}

double normal_angle_rad(const Plane& a, const Plane& b, bool ignore_sign) {
  // atan2 of |cross| and dot: accurate at small angles, unlike acos.
  double c = a.normal.dot(b.normal);
  if (ignore_sign) c = std::abs(c);
  return std::atan2(a.normal.cross(b.normal).norm(), c);
}

double offset_distance_m(const Plane& a, const Plane& b) {
  const double db = a.normal.dot(b.normal) >= 0.0 ? b.d_m : -b.d_m;
  return std::abs(a.d_m - db);
}

double centroid_distance_m(const Plane& a, const Plane& b) {
  return 0.5 * (std::abs(a.signed_distance(b.centroid_m)) +
                std::abs(b.signed_distance(a.centroid_m)));
}

namespace {

using Quad = std::array<Eigen::Vector2d, 4>;

// Whether the projections of two convex quadrilaterals onto `axis` are disjoint.
bool separated_along(const Quad& p, const Quad& q, const Eigen::Vector2d& axis) {
  if (axis.squaredNorm() < 1e-24) return false;
  double pmin = std::numeric_limits<double>::infinity(), pmax = -pmin;
  double qmin = pmin, qmax = -pmin;
  for (const auto& v : p) {
    const double s = axis.dot(v);
    pmin = std::min(pmin, s);
    pmax = std::max(pmax, s);
  }
  for (const auto& v : q) {
    const double s = axis.dot(v);
    qmin = std::min(qmin, s);
    qmax = std::max(qmax, s);
  }
  return pmax < qmin || qmax < pmin;
}

Quad rectangle_in(const Plane& frame_plane, const Plane& p, double margin_m) {
  const Eigen::Vector3d e0 = p.axes.col(0) * (p.half_extent_m(0) + margin_m);
  const Eigen::Vector3d e1 = p.axes.col(1) * (p.half_extent_m(1) + margin_m);
  const std::array<Eigen::Vector3d, 4> corners = {p.centroid_m + e0 + e1, p.centroid_m - e0 + e1,
                                                  p.centroid_m - e0 - e1, p.centroid_m + e0 - e1};
  Quad q;
  for (int i = 0; i < 4; ++i)
    q[i] = frame_plane.axes.transpose() * (corners[i] - frame_plane.centroid_m);
  return q;
}

}  // namespace

bool extents_overlap(const Plane& a, const Plane& b, double margin_m) {
  Plane frame = a;
  if (a.axes.squaredNorm() < 0.5) frame.axes = tangent_basis(a.normal);
  Plane aa = a, bb = b;
  if (aa.axes.squaredNorm() < 0.5) aa.axes = frame.axes;
  if (bb.axes.squaredNorm() < 0.5) bb.axes = tangent_basis(b.normal);
  const Quad pa = rectangle_in(frame, aa, margin_m);
  const Quad pb = rectangle_in(frame, bb, margin_m);
  // Separating-axis test: the edge normals of both convex quadrilaterals.
  for (const Quad* poly : {&pa, &pb}) {
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector2d e = (*poly)[(i + 1) % 4] - (*poly)[i];
      if (separated_along(pa, pb, Eigen::Vector2d(-e.y(), e.x()))) return false;
    }
  }
  // Degenerate quadrilaterals (zero extent, zero margin) have no edge normals: fall back to the
  // in-plane axes so that two separated points are still reported as separate.
  if (separated_along(pa, pb, Eigen::Vector2d::UnitX()) ||
      separated_along(pa, pb, Eigen::Vector2d::UnitY()))
    return false;
  return true;
}

Eigen::Matrix<double, 3, 2> tangent_basis(const Eigen::Vector3d& n) {
  const Eigen::Vector3d u = n.normalized();
  // The coordinate axis least aligned with n, made orthogonal to it.
  Eigen::Index k = 0;
  u.cwiseAbs().minCoeff(&k);
  Eigen::Vector3d e = Eigen::Vector3d::Unit(k);
  const Eigen::Vector3d b0 = (e - u.dot(e) * u).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B.col(0) = b0;
  B.col(1) = u.cross(b0);
  return B;
}

Eigen::Matrix3d covariance_minimal(const Plane& plane) {
  Eigen::Matrix<double, 3, 4> J = Eigen::Matrix<double, 3, 4>::Zero();
  J.topLeftCorner<2, 3>() = tangent_basis(plane.normal).transpose();
  J(2, 3) = 1.0;
  return J * plane.covariance * J.transpose();
}

Eigen::Matrix3d information_minimal(const Plane& plane, double min_variance) {
  const Eigen::Matrix3d C = covariance_minimal(plane);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  const Eigen::Vector3d inv = es.eigenvalues().cwiseMax(min_variance).cwiseInverse();
  return es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
}

Plane fit_plane(const Eigen::Ref<const Eigen::Matrix3Xd>& points, double point_sigma_m,
                const Eigen::Vector3d& viewpoint) {
  internal::Moments m;
  for (Eigen::Index i = 0; i < points.cols(); ++i) m.add(points.col(i));
  Plane p;
  const double floor2 = point_sigma_m > 0.0 ? point_sigma_m * point_sigma_m : 0.0;
  if (!internal::plane_from_moments(m, floor2, viewpoint, &p)) p = Plane{};
  return p;
}

}  // namespace slam::planes
