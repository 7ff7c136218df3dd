#include "triangulation.hpp"

#include <Eigen/SVD>

#include <cmath>
#include <limits>

#include "slam/geometry/so3.hpp"

namespace slam::rgbd::internal {
namespace {

Eigen::Vector3d normalized_ray(const Pinhole& K, const Eigen::Vector2d& uv) {
  return {(uv.x() - K.cx) / K.fx, (uv.y() - K.cy) / K.fy, 1.0};
}

// Linear two-view triangulation on normalized coordinates (Hartley-Zisserman 12.2).
Eigen::Vector3d triangulate_dlt(const Eigen::Matrix<double, 3, 4>& P1, const Eigen::Matrix<double, 3, 4>& P2,
                                const Eigen::Vector3d& x1, const Eigen::Vector3d& x2) {
  Eigen::Matrix4d A;
  A.row(0) = x1.x() * P1.row(2) - P1.row(0);
  A.row(1) = x1.y() * P1.row(2) - P1.row(1);
  A.row(2) = x2.x() * P2.row(2) - P2.row(0);
  A.row(3) = x2.y() * P2.row(2) - P2.row(1);
  const Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d X = svd.matrixV().col(3);
  if (std::abs(X.w()) < 1e-12) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  return X.head<3>() / X.w();
}

double reprojection_chi2(const Pinhole& K, const Eigen::Isometry3d& T_cw, const Eigen::Vector3d& p_world,
                         const map::KeyPointObs& kp, double sigma0) {
  const Eigen::Vector3d pc = T_cw * p_world;
  const Eigen::Vector2d uv(K.fx * pc.x() / pc.z() + K.cx, K.fy * pc.y() / pc.z() + K.cy);
  const double sigma = sigma0 * kp.scale;
  return (uv - kp.uv_px).squaredNorm() / (sigma * sigma);
}

}  // namespace

TriangulationView triangulation_view(const map::KeyFrame& kf) {
  TriangulationView v;
  v.keyframe = kf.id;
  v.T_camera_world = kf.T_world_camera.inverse();
  if (!kf.features) return v;
  const auto& f = *kf.features;
  for (std::size_t i = 0; i < f.points.size() && i < kf.point_ids.size(); ++i) {
    if (kf.point_ids[i] != map::kNoId) continue;
    v.index.push_back(static_cast<int>(i));
    v.keypoints.push_back(f.points[i]);
    v.descriptors.push_back(f.point_descriptors[i]);
  }
  return v;
}

std::vector<TriangulatedPoint> triangulate(const TriangulationView& a, const TriangulationView& b, const Pinhole& K,
                                           const TriangulationOptions& o) {
  std::vector<TriangulatedPoint> out;
  if (a.keypoints.empty() || b.keypoints.empty()) return out;
  const Eigen::Vector3d Ca = a.T_camera_world.inverse().translation();
  const Eigen::Vector3d Cb = b.T_camera_world.inverse().translation();
  if ((Ca - Cb).norm() < o.min_baseline_m) return out;

  // Fundamental matrix from a to b on pixels: x_b^T F x_a = 0.
  const Eigen::Isometry3d T_ba = b.T_camera_world * a.T_camera_world.inverse();
  const Eigen::Matrix3d E = geometry::hat(T_ba.translation()) * T_ba.linear();
  Eigen::Matrix3d K_inv;
  K_inv << 1.0 / K.fx, 0, -K.cx / K.fx, 0, 1.0 / K.fy, -K.cy / K.fy, 0, 0, 1;
  const Eigen::Matrix3d F = K_inv.transpose() * E * K_inv;
  const Eigen::Matrix<double, 3, 4> Pa = a.T_camera_world.matrix().topRows<3>();
  const Eigen::Matrix<double, 3, 4> Pb = b.T_camera_world.matrix().topRows<3>();

  std::vector<bool> used_b(b.keypoints.size(), false);
  for (std::size_t i = 0; i < a.keypoints.size(); ++i) {
    const map::KeyPointObs& ka = a.keypoints[i];
    const Eigen::Vector3d l = F * Eigen::Vector3d(ka.uv_px.x(), ka.uv_px.y(), 1.0);
    const double l_norm2 = l.x() * l.x() + l.y() * l.y();
    if (l_norm2 < 1e-18) continue;
    int best = -1, best_d = 257, second_d = 257;
    for (std::size_t j = 0; j < b.keypoints.size(); ++j) {
      if (used_b[j]) continue;
      const map::KeyPointObs& kb = b.keypoints[j];
      if (std::abs(kb.octave - ka.octave) > 1) continue;
      const double e = l.dot(Eigen::Vector3d(kb.uv_px.x(), kb.uv_px.y(), 1.0));
      const double sigma = o.point_sigma_px * kb.scale;
      if (e * e / l_norm2 > 3.84 * sigma * sigma) continue;  // off the epipolar line (1 dof, 95%)
      const int d = map::hamming(a.descriptors[i], b.descriptors[j]);
      if (d < best_d) {
        second_d = best_d;
        best_d = d;
        best = static_cast<int>(j);
      } else if (d < second_d) {
        second_d = d;
      }
    }
    if (best < 0 || best_d > o.max_hamming) continue;
    if (second_d <= 256 && static_cast<float>(best_d) > o.ratio * static_cast<float>(second_d)) continue;
    const map::KeyPointObs& kb = b.keypoints[static_cast<std::size_t>(best)];

    const Eigen::Vector3d xa = normalized_ray(K, ka.uv_px), xb = normalized_ray(K, kb.uv_px);
    const Eigen::Vector3d ray_a = a.T_camera_world.linear().transpose() * xa;
    const Eigen::Vector3d ray_b = b.T_camera_world.linear().transpose() * xb;
    if (ray_a.normalized().dot(ray_b.normalized()) > o.max_parallax_cos) continue;
    const Eigen::Vector3d P = triangulate_dlt(Pa, Pb, xa, xb);
    if (!P.allFinite()) continue;
    if ((a.T_camera_world * P).z() <= 0.0 || (b.T_camera_world * P).z() <= 0.0) continue;
    if (reprojection_chi2(K, a.T_camera_world, P, ka, o.point_sigma_px) > o.chi2 ||
        reprojection_chi2(K, b.T_camera_world, P, kb, o.point_sigma_px) > o.chi2) {
      continue;
    }
    const double da = (P - Ca).norm(), db = (P - Cb).norm();
    if (da > o.max_distance_m || db > o.max_distance_m || db <= 0.0) continue;
    // The distance ratio must agree with the octaves' (ORB-SLAM2, with 1.5 x the scale factor).
    const double ratio_dist = da / db, ratio_octave = ka.scale / kb.scale, factor = 1.5 * o.scale_factor;
    if (ratio_dist * factor < ratio_octave || ratio_dist > ratio_octave * factor) continue;
    used_b[static_cast<std::size_t>(best)] = true;
    out.push_back({a.index[i], b.index[static_cast<std::size_t>(best)], P});
  }
  return out;
}

}  // namespace slam::rgbd::internal
