#pragma once
// Internal: incremental plane-fit moments shared by plane.cpp and plane_extractor.cpp.

#include <Eigen/Core>

#include "slam/planes/plane.hpp"

namespace slam::planes::internal {

/// Count, sum and sum of outer products of 3D points (and the sum of the noise model's sigma^2),
/// enough to fit a plane and to merge two fits by addition.
struct Moments {
  double n = 0.0;
  double sx = 0.0, sy = 0.0, sz = 0.0;
  double sxx = 0.0, sxy = 0.0, sxz = 0.0, syy = 0.0, syz = 0.0, szz = 0.0;
  double s_sigma2 = 0.0;  // sum of sigma(z)^2 over the points (m^2)

  void add(const Eigen::Vector3d& p, double sigma2 = 0.0) { add(p.x(), p.y(), p.z(), sigma2); }
  void add(double x, double y, double z, double sigma2 = 0.0) {
    n += 1.0;
    sx += x; sy += y; sz += z;
    sxx += x * x; sxy += x * y; sxz += x * z;
    syy += y * y; syz += y * z; szz += z * z;
    s_sigma2 += sigma2;
  }
  Moments& operator+=(const Moments& o) {
    n += o.n;
    sx += o.sx; sy += o.sy; sz += o.sz;
    sxx += o.sxx; sxy += o.sxy; sxz += o.sxz;
    syy += o.syy; syz += o.syz; szz += o.szz;
    s_sigma2 += o.s_sigma2;
    return *this;
  }
  friend Moments operator+(Moments a, const Moments& b) { return a += b; }

  Eigen::Vector3d centroid() const { return Eigen::Vector3d(sx, sy, sz) / n; }
  /// sum (p - c)(p - c)^T.
  Eigen::Matrix3d centered_scatter() const {
    const Eigen::Vector3d c = centroid();
    Eigen::Matrix3d S;
    S << sxx - sx * c.x(), sxy - sx * c.y(), sxz - sx * c.z(),
         sxy - sy * c.x(), syy - sy * c.y(), syz - sy * c.z(),
         sxz - sz * c.x(), syz - sz * c.y(), szz - sz * c.z();
    return S;
  }
  /// (sum (p - c)(p - c)^T) / n.
  Eigen::Matrix3d covariance() const { return centered_scatter() / n; }
};

/// 4 x 4 covariance of (n, d) from the scatter's eigen decomposition (ascending eigenvalues of
/// the un-normalized scatter, eigenvectors as columns, column 0 = normal) and the per-point
/// variance sigma2 (m^2).
Eigen::Matrix4d hesse_covariance(const Eigen::Vector3d& centroid,
                                 const Eigen::Matrix3d& eigenvectors,
                                 const Eigen::Vector3d& scatter_eigenvalues, double count,
                                 double sigma2);

/// Fills `plane` from moments (normal toward `viewpoint`, covariance with per-point variance
/// max(fit MSE, sigma2_floor)). False when there are fewer than 3 points or they are collinear.
bool plane_from_moments(const Moments& m, double sigma2_floor, const Eigen::Vector3d& viewpoint,
                        Plane* plane);

}  // namespace slam::planes::internal
