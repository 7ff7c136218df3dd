// Depth clouds and point-to-plane ICP for depth-geometry loops (depth_icp.hpp, docs/loop.md).

#include "slam/loop/depth_icp.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "depth_reader.hpp"
#include "slam/geometry/camera.hpp"

namespace slam::loop {

namespace {

using internal::DepthReader;

using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Vector6 = Eigen::Matrix<double, 6, 1>;

double smallest_eigen(const Matrix6& H, Vector6* weakest) {
  Eigen::SelfAdjointEigenSolver<Matrix6> es(H);
  if (es.info() != Eigen::Success) return 0.0;
  if (weakest) *weakest = es.eigenvectors().col(0);
  return std::max(0.0, es.eigenvalues()(0));
}

Eigen::Isometry3d exp_se3(const Vector6& xi) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d w = xi.head<3>();
  const double angle = w.norm();
  if (angle > 1e-12) T.linear() = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
  T.translation() = xi.tail<3>();
  return T;
}

}  // namespace

std::size_t DepthCloud::bytes() const {
  return points.capacity() * sizeof(Eigen::Vector3f) + normals.capacity() * sizeof(Eigen::Vector3f) +
         cell.capacity() * sizeof(std::int32_t) + sizeof(DepthCloud);
}

double icp_conditioning(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3d>& normals,
                        double rotation_scale_m, Vector6* weakest) {
  const std::size_t n = std::min(points.size(), normals.size());
  if (n < 6 || !std::isfinite(rotation_scale_m)) return 0.0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) c += points[i];
  c /= static_cast<double>(n);
  // The scale of a rotation: given, or the points' RMS distance from their centroid (a rotation
  // of 1 rad then moves the points by about that much, as a translation of that length does).
  double L = rotation_scale_m;
  if (!(L > 0)) {
    double sum2 = 0.0;
    for (std::size_t i = 0; i < n; ++i) sum2 += (points[i] - c).squaredNorm();
    L = std::sqrt(sum2 / static_cast<double>(n));
    if (!(L > 1e-6)) return 0.0;
  }
  Matrix6 H = Matrix6::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    Vector6 J;
    J.head<3>() = (points[i] - c).cross(normals[i]) / L;
    J.tail<3>() = normals[i];
    H.noalias() += J * J.transpose();
  }
  return smallest_eigen(H / static_cast<double>(n), weakest);
}

DepthCloud make_depth_cloud(const api::Image& depth, const api::CameraIntrinsics& camera,
                            const DepthCloudOptions& options) {
  DepthCloud cloud;
  cloud.camera = camera;
  cloud.step_px = std::max(1, options.grid_step_px);
  if (!internal::usable_depth(depth, camera)) return cloud;
  const geometry::PinholeCamera pinhole(camera);
  const DepthReader reader(depth, options.min_depth_m, options.max_depth_m);
  const int step = cloud.step_px;
  cloud.cols = (camera.width + step - 1) / step;
  cloud.rows = (camera.height + step - 1) / step;
  cloud.cell.assign(static_cast<std::size_t>(cloud.cols) * static_cast<std::size_t>(cloud.rows), -1);
  cloud.points.reserve(cloud.cell.size());
  cloud.normals.reserve(cloud.cell.size());
  const auto point = [&](int u, int v, double z) { return pinhole.unproject(Eigen::Vector2d(u, v), z); };
  std::vector<Eigen::Vector3d> pts, nrm;
  pts.reserve(cloud.cell.size());
  nrm.reserve(cloud.cell.size());
  // The normal: a plane fitted to the patch around the sample (the pixels within
  // normal_radius_px, every normal_stride_px, on the sample's side of any depth edge).
  const int radius = std::max(1, options.normal_radius_px), stride = std::max(1, options.normal_stride_px);
  const int per_side = 2 * (radius / stride) + 1;
  const int min_patch = std::max(6, static_cast<int>(std::ceil(0.6 * per_side * per_side)));
  for (int r = 0; r < cloud.rows; ++r) {
    for (int c = 0; c < cloud.cols; ++c) {
      const int u = c * step, v = r * step;
      const double z = reader.at(u, v);
      if (z <= 0.0) continue;
      const double jump = options.max_relative_depth_jump * z;
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
      int count = 0;
      for (int dv = -(radius / stride) * stride; dv <= radius; dv += stride) {
        for (int du = -(radius / stride) * stride; du <= radius; du += stride) {
          const double zi = reader.at(u + du, v + dv);
          if (zi <= 0.0 || std::abs(zi - z) > jump) continue;
          const Eigen::Vector3d q = point(u + du, v + dv, zi);
          sum += q;
          sum2.noalias() += q * q.transpose();
          ++count;
        }
      }
      if (count < min_patch) continue;  // an edge, or holes
      const Eigen::Vector3d mean = sum / count;
      const Eigen::Matrix3d cov = sum2 / count - mean * mean.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      es.computeDirect(cov);
      if (es.info() != Eigen::Success || !es.eigenvalues().allFinite()) continue;
      // Not a plane (a corner, an edge inside the patch): the smallest spread must be small
      // against the others.
      if (!(es.eigenvalues()(0) <= 0.1 * es.eigenvalues()(1))) continue;
      Eigen::Vector3d n = es.eigenvectors().col(0);
      const Eigen::Vector3d p = point(u, v, z);
      if (n.dot(p) > 0) n = -n;  // facing the camera
      cloud.cell[static_cast<std::size_t>(r) * static_cast<std::size_t>(cloud.cols) + static_cast<std::size_t>(c)] =
          static_cast<std::int32_t>(cloud.points.size());
      cloud.points.push_back(p.cast<float>());
      cloud.normals.push_back(n.cast<float>());
      pts.push_back(p);
      nrm.push_back(n);
    }
  }
  cloud.points.shrink_to_fit();
  cloud.normals.shrink_to_fit();
  cloud.structure_eigenvalue = icp_conditioning(pts, nrm, IcpOptions{}.rotation_scale_m);
  return cloud;
}

IcpResult align_point_to_plane(const DepthCloud& source, const DepthCloud& target,
                               const Eigen::Isometry3d& T_target_source_init, const IcpOptions& options) {
  IcpResult result;
  result.T_target_source = T_target_source_init;
  if (source.empty() || target.empty() || target.cols <= 0 || target.rows <= 0 ||
      !T_target_source_init.matrix().allFinite()) {
    return result;
  }
  const geometry::PinholeCamera pinhole(target.camera);
  const double cos_normal = std::cos(options.max_normal_angle_rad);
  const int radius = std::max(0, options.search_radius_cells);
  const int shrink = std::max(1, options.shrink_iterations);
  Eigen::Isometry3d T = T_target_source_init;

  struct Match {
    Eigen::Vector3d q;  // source point moved into the target frame
    Eigen::Vector3d n;  // target normal
    double r = 0.0;     // point-to-plane residual
  };
  std::vector<Match> matches;
  matches.reserve(source.size());
  // Correspondences under T within max_m: the nearest target sample in the window around where
  // the moved source point projects, with agreeing normals.
  const auto associate = [&](double max_m) {
    matches.clear();
    const Eigen::Matrix3d R = T.linear();
    const double max2 = max_m * max_m;
    for (std::size_t i = 0; i < source.size(); ++i) {
      const Eigen::Vector3d q = T * source.points[i].cast<double>();
      const auto uv = pinhole.project(q);
      if (!uv) continue;
      const int c0 = static_cast<int>(std::lround(uv->x() / target.step_px));
      const int r0 = static_cast<int>(std::lround(uv->y() / target.step_px));
      if (c0 < -radius || r0 < -radius || c0 >= target.cols + radius || r0 >= target.rows + radius) continue;
      const Eigen::Vector3d ns = R * source.normals[i].cast<double>();
      double best = max2;
      int best_j = -1;
      for (int r = std::max(0, r0 - radius); r <= std::min(target.rows - 1, r0 + radius); ++r) {
        for (int c = std::max(0, c0 - radius); c <= std::min(target.cols - 1, c0 + radius); ++c) {
          const std::int32_t j = target.cell[static_cast<std::size_t>(r) * static_cast<std::size_t>(target.cols) +
                                             static_cast<std::size_t>(c)];
          if (j < 0) continue;
          const double d2 = (target.points[static_cast<std::size_t>(j)].cast<double>() - q).squaredNorm();
          if (d2 < best) {
            best = d2;
            best_j = j;
          }
        }
      }
      if (best_j < 0) continue;
      const Eigen::Vector3d nt = target.normals[static_cast<std::size_t>(best_j)].cast<double>();
      if (nt.dot(ns) < cos_normal) continue;
      const Eigen::Vector3d pt = target.points[static_cast<std::size_t>(best_j)].cast<double>();
      matches.push_back({q, nt, nt.dot(q - pt)});
    }
  };

  for (int it = 0; it < options.max_iterations; ++it) {
    const double a = std::min(1.0, static_cast<double>(it) / shrink);
    const double max_m = options.max_correspondence_start_m +
                         a * (options.max_correspondence_end_m - options.max_correspondence_start_m);
    associate(max_m);
    result.iterations = it + 1;
    if (matches.size() < 6) return result;
    Matrix6 H = Matrix6::Zero();
    Vector6 g = Vector6::Zero();
    for (const Match& m : matches) {
      Vector6 J;
      J.head<3>() = m.q.cross(m.n);
      J.tail<3>() = m.n;
      const double w = std::abs(m.r) <= options.huber_m ? 1.0 : options.huber_m / std::abs(m.r);
      H.noalias() += w * J * J.transpose();
      g.noalias() += w * J * m.r;
    }
    // A touch of damping keeps an unconstrained direction (a plane's slide) from moving at all:
    // the conditioning decides about it below, the update must not make it up.
    H.diagonal().array() += 1e-6 * std::max(1.0, H.trace());
    const Vector6 xi = H.ldlt().solve(-g);
    if (!xi.allFinite()) return result;
    T = exp_se3(xi) * T;
    if (a >= 1.0 && xi.head<3>().norm() < options.convergence_step && xi.tail<3>().norm() < options.convergence_step) {
      result.converged = true;
      break;
    }
  }
  // The final fit: inliers at the end distance, their residual and conditioning.
  associate(options.max_correspondence_end_m);
  result.T_target_source = T;
  result.inliers = static_cast<int>(matches.size());
  result.inlier_fraction = static_cast<double>(matches.size()) / static_cast<double>(source.size());
  if (matches.empty()) {
    result.converged = false;
    return result;
  }
  double sum2 = 0.0;
  std::vector<Eigen::Vector3d> pts, nrm;
  pts.reserve(matches.size());
  nrm.reserve(matches.size());
  for (const Match& m : matches) {
    sum2 += m.r * m.r;
    pts.push_back(m.q);
    nrm.push_back(m.n);
  }
  result.rmse_m = std::sqrt(sum2 / static_cast<double>(matches.size()));
  result.min_eigenvalue = icp_conditioning(pts, nrm, options.rotation_scale_m, &result.weakest_direction);
  return result;
}

}  // namespace slam::loop
