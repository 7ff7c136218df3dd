#include "slam/geometry/camera.hpp"

#include <stdexcept>
#include <string>

namespace slam::geometry {
namespace {
constexpr double kMinDepth = 1e-6;
}

PinholeCamera::PinholeCamera(const api::CameraIntrinsics& intrinsics) : intrinsics_(intrinsics) {
  if (!(intrinsics.fx > 0.0) || !(intrinsics.fy > 0.0)) {
    throw std::invalid_argument("camera: focal lengths must be > 0");
  }
  if (intrinsics.width <= 0 || intrinsics.height <= 0) {
    throw std::invalid_argument("camera: image size must be > 0");
  }
  const auto& d = intrinsics.distortion;
  if (!d.empty() && d.size() != 4 && d.size() != 5) {
    throw std::invalid_argument("camera: distortion needs 4 or 5 coefficients (k1 k2 p1 p2 [k3]), got " +
                                std::to_string(d.size()));
  }
  for (std::size_t i = 0; i < d.size(); ++i) {
    d_[i] = d[i];
    if (d[i] != 0.0) has_distortion_ = true;
  }
}

Eigen::Vector2d PinholeCamera::distort(const Eigen::Vector2d& xn, Eigen::Matrix2d* jacobian) const {
  const double x = xn.x();
  const double y = xn.y();
  const double k1 = d_[0], k2 = d_[1], p1 = d_[2], p2 = d_[3], k3 = d_[4];
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const Eigen::Vector2d out(x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y);
  if (jacobian) {
    const double dradial_dr2 = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
    (*jacobian)(0, 0) = radial + 2.0 * x * x * dradial_dr2 + 2.0 * p1 * y + 6.0 * p2 * x;
    (*jacobian)(0, 1) = 2.0 * x * y * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y;
    (*jacobian)(1, 0) = 2.0 * x * y * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y;
    (*jacobian)(1, 1) = radial + 2.0 * y * y * dradial_dr2 + 6.0 * p1 * y + 2.0 * p2 * x;
  }
  return out;
}

Eigen::Vector2d PinholeCamera::undistort(const Eigen::Vector2d& xd) const {
  if (!has_distortion_) return xd;
  Eigen::Vector2d x = xd;
  for (int iter = 0; iter < 20; ++iter) {
    Eigen::Matrix2d J;
    const Eigen::Vector2d r = distort(x, &J) - xd;
    if (r.squaredNorm() < 1e-28) break;
    x -= J.lu().solve(r);
  }
  return x;
}

std::optional<Eigen::Vector2d> PinholeCamera::project(const Eigen::Vector3d& p_camera) const {
  return project(p_camera, nullptr);
}

std::optional<Eigen::Vector2d> PinholeCamera::project(const Eigen::Vector3d& p,
                                                      Eigen::Matrix<double, 2, 3>* jacobian) const {
  if (!(p.z() > kMinDepth)) return std::nullopt;
  const double inv_z = 1.0 / p.z();
  const Eigen::Vector2d xn(p.x() * inv_z, p.y() * inv_z);
  Eigen::Matrix2d J_dist = Eigen::Matrix2d::Identity();
  const Eigen::Vector2d xd = has_distortion_ ? distort(xn, &J_dist) : xn;
  const Eigen::Vector2d uv(intrinsics_.fx * xd.x() + intrinsics_.cx,
                           intrinsics_.fy * xd.y() + intrinsics_.cy);
  if (jacobian) {
    Eigen::Matrix<double, 2, 3> J_norm;
    J_norm << inv_z, 0.0, -p.x() * inv_z * inv_z,  //
        0.0, inv_z, -p.y() * inv_z * inv_z;
    const Eigen::Matrix2d F = Eigen::Vector2d(intrinsics_.fx, intrinsics_.fy).asDiagonal();
    *jacobian = F * J_dist * J_norm;
  }
  return uv;
}

Eigen::Vector3d PinholeCamera::unproject(const Eigen::Vector2d& uv, double depth) const {
  const Eigen::Vector2d xd((uv.x() - intrinsics_.cx) / intrinsics_.fx,
                           (uv.y() - intrinsics_.cy) / intrinsics_.fy);
  const Eigen::Vector2d xn = undistort(xd);
  return Eigen::Vector3d(xn.x() * depth, xn.y() * depth, depth);
}

bool PinholeCamera::in_image(const Eigen::Vector2d& uv, double border_px) const {
  return uv.x() >= border_px && uv.y() >= border_px &&
         uv.x() <= intrinsics_.width - 1 - border_px && uv.y() <= intrinsics_.height - 1 - border_px;
}

}  // namespace slam::geometry
