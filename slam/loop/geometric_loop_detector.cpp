// Loops from depth geometry alone (geometric_loop_detector.hpp, docs/loop.md).

#include "slam/loop/geometric_loop_detector.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace slam::loop {

GeometricLoopDetector::GeometricLoopDetector(const LoopDetectorOptions& drift, const GeometricLoopOptions& options)
    : drift_(drift), options_(options) {
  const auto& o = options_;
  if (!(o.max_view_angle_rad > 0) || o.min_inliers < 6 || !(o.min_inlier_fraction >= 0 && o.min_inlier_fraction <= 1) ||
      !(o.max_rmse_m > 0) || !(o.min_eigenvalue >= 0) || !(o.min_structure_fraction >= 0) ||
      o.keyframes_between_loops < 0 || o.icp.max_iterations < 1 || !(o.icp.max_correspondence_end_m > 0) ||
      !(o.icp.max_correspondence_start_m >= o.icp.max_correspondence_end_m) || !(o.icp.rotation_scale_m >= 0) ||
      !(o.icp.huber_m > 0) || o.cloud.grid_step_px < 1 || !(o.cloud.max_depth_m > o.cloud.min_depth_m) ||
      !(drift_.max_correction_floor_m >= 0) || !(drift_.max_correction_fraction >= 0) ||
      !(drift_.max_rotation_correction_rad >= 0)) {
    throw std::invalid_argument("geometric loop detector: options out of range");
  }
}

bool GeometricLoopDetector::has_structure(const DepthCloud* cloud) const {
  return cloud && !cloud->empty() && static_cast<int>(cloud->size()) >= options_.min_inliers &&
         cloud->structure_eigenvalue >= options_.min_structure_fraction * options_.min_eigenvalue;
}

void GeometricLoopDetector::add(map::Id id, api::Time t, const Eigen::Isometry3d& T_world_camera,
                                std::shared_ptr<const DepthCloud> cloud) {
  if (!keyframes_.empty() && id <= keyframes_.back().id) {
    throw std::invalid_argument("geometric loop detector: keyframe id " + std::to_string(id) +
                                " not above the previous " + std::to_string(keyframes_.back().id));
  }
  double step_m = keyframes_.empty()
                      ? 0.0
                      : (T_world_camera.translation() - keyframes_.back().T_world_camera.translation()).norm();
  if (!std::isfinite(step_m)) step_m = 0.0;
  const double path_m = keyframes_.empty() ? 0.0 : keyframes_.back().path_m + step_m;
  // Only clouds with structure are kept: the others could never verify a loop.
  if (!has_structure(cloud.get())) cloud.reset();
  keyframes_.push_back({id, t, T_world_camera, path_m, std::move(cloud)});
  ++keyframes_since_loop_;
}

void GeometricLoopDetector::insert(map::Id id, api::Time t, const Eigen::Isometry3d& T_world_camera,
                                   std::shared_ptr<const DepthCloud> cloud, bool loop) {
  add(id, t, T_world_camera, std::move(cloud));
  if (loop) keyframes_since_loop_ = 0;
}

std::optional<LoopCandidate> GeometricLoopDetector::process(map::Id id, api::Time t,
                                                            const Eigen::Isometry3d& T_world_camera,
                                                            std::shared_ptr<const DepthCloud> cloud) {
  report_ = {};
  const bool usable = has_structure(cloud.get()) && T_world_camera.matrix().allFinite();
  add(id, t, T_world_camera, std::move(cloud));
  if (!usable) {
    report_.rejection = GeometricRejection::kNoCloud;
    return std::nullopt;
  }
  const Stored& query = keyframes_.back();
  if (keyframes_since_loop_ <= options_.keyframes_between_loops) {
    report_.rejection = GeometricRejection::kNoCandidate;
    return std::nullopt;
  }
  // The drift bound of the ORB detector's plausibility check, for the path between the two.
  const auto bound_m = [&](const Stored& m) { return max_correction_m(drift_, query.path_m - m.path_m); };
  const Eigen::Vector3d axis = T_world_camera.linear().col(2);
  struct Near {
    const Stored* kf;
    double distance_m;
  };
  std::vector<Near> near;
  const double min_gap_ns = drift_.database.min_time_gap_s * 1e9;
  for (std::size_t i = 0; i + 1 < keyframes_.size(); ++i) {
    const Stored& m = keyframes_[i];
    if (!m.cloud) continue;
    // Near in id or time is no loop (the database's rule).
    if (query.id - m.id <= drift_.database.min_id_gap || std::abs(static_cast<double>(t.ns() - m.t.ns())) < min_gap_ns) {
      continue;
    }
    const double d = (m.T_world_camera.translation() - T_world_camera.translation()).norm();
    if (!(d <= bound_m(m))) continue;
    const double cos_angle = std::clamp(axis.dot(m.T_world_camera.linear().col(2)), -1.0, 1.0);
    if (!(std::acos(cos_angle) <= options_.max_view_angle_rad)) continue;
    near.push_back({&m, d});
  }
  if (near.empty()) {
    report_.rejection = GeometricRejection::kNoCandidate;
    return std::nullopt;
  }
  std::sort(near.begin(), near.end(), [](const Near& a, const Near& b) { return a.distance_m < b.distance_m; });
  if (near.size() > options_.max_candidates) near.resize(options_.max_candidates);

  GeometricRejection why = GeometricRejection::kIcp;
  const auto note = [&why](GeometricRejection r) { why = static_cast<int>(r) > static_cast<int>(why) ? r : why; };
  for (const Near& n : near) {
    const Stored& m = *n.kf;
    ++report_.candidates;
    // Tracking's (corrected) relative pose: the initial guess, and what the correction is
    // measured against.
    const Eigen::Isometry3d T_tracked = m.T_world_camera.inverse() * T_world_camera;
    const IcpResult icp = align_point_to_plane(*query.cloud, *m.cloud, T_tracked, options_.icp);
    if (!icp.converged || icp.inliers < options_.min_inliers || icp.inlier_fraction < options_.min_inlier_fraction ||
        !(icp.rmse_m <= options_.max_rmse_m)) {
      note(GeometricRejection::kIcp);
      continue;
    }
    report_.best_eigenvalue = std::max(report_.best_eigenvalue, icp.min_eigenvalue);
    if (!(icp.min_eigenvalue >= options_.min_eigenvalue)) {
      note(GeometricRejection::kDegenerate);
      continue;
    }
    const Eigen::Isometry3d correction = T_tracked.inverse() * icp.T_target_source;
    if (!correction_plausible(drift_, correction, query.path_m - m.path_m)) {
      note(GeometricRejection::kImplausible);
      continue;
    }
    LoopCandidate loop;
    loop.query_id = query.id;
    loop.match_id = m.id;
    loop.matches = icp.inliers;
    loop.inliers = icp.inliers;
    loop.T_match_query = icp.T_target_source;
    loop.geometry = LoopGeometry::kDepthIcp;
    keyframes_since_loop_ = 0;
    report_.rejection = GeometricRejection::kNone;
    return loop;
  }
  report_.rejection = why;
  return std::nullopt;
}

void GeometricLoopDetector::set_pose(map::Id id, const Eigen::Isometry3d& T_world_camera) {
  const auto it = std::lower_bound(keyframes_.begin(), keyframes_.end(), id,
                                   [](const Stored& s, map::Id key) { return s.id < key; });
  if (it != keyframes_.end() && it->id == id) it->T_world_camera = T_world_camera;
}

std::size_t GeometricLoopDetector::stored() const {
  return static_cast<std::size_t>(
      std::count_if(keyframes_.begin(), keyframes_.end(), [](const Stored& s) { return s.cloud != nullptr; }));
}

std::size_t GeometricLoopDetector::stored_bytes() const {
  std::size_t b = 0;
  for (const Stored& s : keyframes_) b += s.cloud ? s.cloud->bytes() : 0;
  return b;
}

}  // namespace slam::loop
