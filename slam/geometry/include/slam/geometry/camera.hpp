#pragma once
/// @file
/// Pinhole camera with radial-tangential (plumb bob) distortion, as OpenCV and the TUM RGB-D
/// benchmark define it: k1, k2, p1, p2, k3.

#include <Eigen/Core>
#include <array>
#include <optional>

#include "api/calibration.hpp"

namespace slam::geometry {

class PinholeCamera {
 public:
  /// Throws std::invalid_argument for non-positive focal lengths or image size.
  explicit PinholeCamera(const api::CameraIntrinsics& intrinsics);

  /// Projects a point in the camera frame (z forward, metres) to pixels; nullopt when the point is
  /// not in front of the camera (z <= 1e-6).
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& p_camera) const;
  /// As project(), also writing d(pixel)/d(p_camera) (2 x 3) when jacobian is given.
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& p_camera,
                                         Eigen::Matrix<double, 2, 3>* jacobian) const;
  /// The point in the camera frame seen at pixel `uv` with depth (z, metres) `depth`.
  Eigen::Vector3d unproject(const Eigen::Vector2d& uv, double depth) const;

  /// Normalized image coordinates (x/z, y/z) -> distorted normalized coordinates.
  Eigen::Vector2d distort(const Eigen::Vector2d& xn,
                          Eigen::Matrix2d* jacobian = nullptr) const;
  /// Inverse of distort() by Gauss-Newton; exact to ~1e-12 inside the image.
  Eigen::Vector2d undistort(const Eigen::Vector2d& xd) const;

  bool in_image(const Eigen::Vector2d& uv, double border_px = 0.0) const;
  bool has_distortion() const { return has_distortion_; }
  const api::CameraIntrinsics& intrinsics() const { return intrinsics_; }

 private:
  api::CameraIntrinsics intrinsics_;
  std::array<double, 5> d_{};  // k1 k2 p1 p2 k3
  bool has_distortion_ = false;
};

}  // namespace slam::geometry
