#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>

#include "slam/features/depth.hpp"
#include "slam/features/lines.hpp"
#include "slam/geometry/camera.hpp"

namespace slam::features {
namespace {

// Squared distance of p to the line through a with unit direction d.
double line_distance2(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                      const Eigen::Vector3d& d) {
  const Eigen::Vector3d v = p - a;
  return (v - v.dot(d) * d).squaredNorm();
}

}  // namespace

double depth_at(const api::Image& depth, int x, int y, double min_m, double max_m) {
  if (x < 0 || y < 0 || x >= depth.width || y >= depth.height) return 0.0;
  const std::uint8_t* row = depth.data->data() + depth.step * static_cast<std::size_t>(y);
  double z = 0.0;
  if (depth.format == api::PixelFormat::kDepthU16) {
    std::uint16_t v;
    std::memcpy(&v, row + 2 * static_cast<std::size_t>(x), 2);
    z = static_cast<double>(v) / depth.depth_scale;
  } else {
    float v;
    std::memcpy(&v, row + 4 * static_cast<std::size_t>(x), 4);
    z = std::isfinite(v) ? static_cast<double>(v) : 0.0;
  }
  return (z >= min_m && z <= max_m) ? z : 0.0;
}

std::optional<LineSegment3d> backproject_line(const LineSegment& segment, const api::Image& depth,
                                              const api::CameraIntrinsics& intrinsics,
                                              const BackprojectOptions& options) {
  if (depth.empty()) throw std::invalid_argument("backproject_line: empty depth image");
  if (depth.format != api::PixelFormat::kDepthU16 && depth.format != api::PixelFormat::kDepthF32) {
    throw std::invalid_argument("backproject_line: not a depth image");
  }
  if (depth.width != intrinsics.width || depth.height != intrinsics.height) {
    throw std::invalid_argument("backproject_line: depth image " + std::to_string(depth.width) +
                                "x" + std::to_string(depth.height) + ", calibration " +
                                std::to_string(intrinsics.width) + "x" +
                                std::to_string(intrinsics.height));
  }
  const std::size_t bpp = depth.format == api::PixelFormat::kDepthU16 ? 2 : 4;
  if (depth.step < bpp * depth.width ||
      depth.data->size() < depth.step * (depth.height - 1) + bpp * depth.width) {
    throw std::invalid_argument("backproject_line: depth buffer smaller than its size");
  }
  if (depth.format == api::PixelFormat::kDepthU16 && !(depth.depth_scale > 0.0)) {
    throw std::invalid_argument("backproject_line: depth_scale <= 0");
  }
  const double length = segment.length_px();
  if (!(length >= 2.0) || !segment.start.allFinite() || !segment.end.allFinite()) {
    return std::nullopt;
  }

  const geometry::PinholeCamera camera(intrinsics);
  // Ray (x/z, y/z, 1) of a pixel.
  auto ray = [&](const Eigen::Vector2d& uv) -> Eigen::Vector3d {
    Eigen::Vector2d xn((uv.x() - intrinsics.cx) / intrinsics.fx,
                       (uv.y() - intrinsics.cy) / intrinsics.fy);
    if (camera.has_distortion()) xn = camera.undistort(xn);
    return Eigen::Vector3d(xn.x(), xn.y(), 1.0);
  };

  const Eigen::Vector2d a = segment.start.cast<double>();
  const Eigen::Vector2d b = segment.end.cast<double>();
  const Eigen::Vector2d normal = Eigen::Vector2d(-(b - a).y(), (b - a).x()) / length;
  const int n =
      std::clamp(static_cast<int>(std::floor(length)) + 1, 2, std::max(options.max_samples, 2));
  auto threshold_m = [&](double z) { return options.inlier_base_m + options.inlier_per_m2 * z * z; };
  auto threshold2 = [&](const Eigen::Vector3d& p) {
    const double t = threshold_m(p.z());
    return t * t;
  };
  std::vector<Eigen::Vector3d> points;
  points.reserve(n);
  std::vector<double> across;
  across.reserve(2 * static_cast<std::size_t>(std::max(options.across_px, 0)) + 1);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d p = a + (b - a) * (static_cast<double>(i) / (n - 1));
    // The nearest surface across the segment: on an occluding edge the segment belongs to the
    // foreground, and the background behind it is the depth edge to reject. Its depth is the
    // mean of the samples within the inlier threshold of the nearest one, not the nearest
    // sample itself: the minimum of k noisy samples of one surface is biased towards the camera
    // (by 0.85 sigma for k = 3, -0.5% of the depth at 3 m with the simulator's noise), and
    // lines mapped too close shrink the trajectory (docs/omff.md, "Scale").
    across.clear();
    for (int o = -options.across_px; o <= options.across_px; ++o) {
      const Eigen::Vector2d q = p + static_cast<double>(o) * normal;
      const double zq =
          depth_at(depth, static_cast<int>(std::lround(q.x())),
                   static_cast<int>(std::lround(q.y())), options.min_depth_m, options.max_depth_m);
      if (zq > 0.0) across.push_back(zq);
    }
    if (across.empty()) continue;
    const double z_near = *std::min_element(across.begin(), across.end());
    const double limit = z_near + threshold_m(z_near);
    double sum = 0.0;
    int count = 0;
    for (const double zq : across) {
      if (zq <= limit) {
        sum += zq;
        ++count;
      }
    }
    points.push_back(ray(p) * (sum / count));
  }
  const int m = static_cast<int>(points.size());
  if (m < std::max(options.min_inliers, 2)) return std::nullopt;

  auto inliers_of = [&](const Eigen::Vector3d& p0, const Eigen::Vector3d& d,
                        std::vector<int>* out) {
    out->clear();
    for (int i = 0; i < m; ++i) {
      if (line_distance2(points[i], p0, d) <= threshold2(points[i])) out->push_back(i);
    }
  };

  // RANSAC over pairs of samples (fixed seed: the same input gives the same line).
  std::mt19937 rng(12345u);
  std::uniform_int_distribution<int> pick(0, m - 1);
  std::vector<int> best_inliers;
  std::vector<int> inliers;
  for (int it = 0; it < options.ransac_iterations; ++it) {
    // The first hypothesis is the two ends, the rest random pairs.
    const int i = it == 0 ? 0 : pick(rng);
    const int j = it == 0 ? m - 1 : pick(rng);
    const Eigen::Vector3d d = points[j] - points[i];
    if (i == j || d.norm() < 1e-6) continue;
    inliers_of(points[i], d.normalized(), &inliers);
    if (inliers.size() > best_inliers.size()) best_inliers.swap(inliers);
  }
  if (static_cast<int>(best_inliers.size()) < 2) return std::nullopt;

  // Least squares (principal axis of the inliers), then once more on its own inliers.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();
  for (int round = 0; round < 2; ++round) {
    centroid.setZero();
    for (const int k : best_inliers) centroid += points[k];
    centroid /= static_cast<double>(best_inliers.size());
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (const int k : best_inliers) {
      const Eigen::Vector3d v = points[k] - centroid;
      scatter += v * v.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
    direction = eig.eigenvectors().col(2).normalized();
    inliers_of(centroid, direction, &inliers);
    if (inliers.size() < 2) return std::nullopt;
    best_inliers.swap(inliers);
  }
  const int num_inliers = static_cast<int>(best_inliers.size());
  if (num_inliers < options.min_inliers ||
      num_inliers < options.min_inlier_ratio * static_cast<double>(m)) {
    return std::nullopt;
  }
  double sum2 = 0.0;
  for (const int k : best_inliers) sum2 += line_distance2(points[k], centroid, direction);

  // Endpoints: the points of the fitted line closest to the rays of the 2D endpoints.
  auto on_ray = [&](const Eigen::Vector3d& r) -> std::optional<Eigen::Vector3d> {
    // Minimise |centroid + s direction - t r| over s, t.
    const Eigen::Vector3d rn = r.normalized();
    const double c = direction.dot(rn);
    const double denom = 1.0 - c * c;
    if (denom < 1e-6) return std::nullopt;  // line (nearly) along the viewing ray
    const Eigen::Vector3d w = centroid;     // ray origin is the camera centre
    const double s = (c * w.dot(rn) - w.dot(direction)) / denom;
    Eigen::Vector3d p = centroid + s * direction;
    if (p.z() < options.min_depth_m) return std::nullopt;
    return p;
  };
  const auto p_start = on_ray(ray(a));
  const auto p_end = on_ray(ray(b));
  if (!p_start || !p_end) return std::nullopt;

  LineSegment3d out;
  out.start_camera = *p_start;
  out.end_camera = *p_end;
  out.num_inliers = num_inliers;
  out.num_samples = m;
  out.rms_m = std::sqrt(sum2 / num_inliers);
  return out;
}

}  // namespace slam::features
