// Loops from the depth's geometry and the floor's texture (geometric_loop_detector.hpp, docs/loop.md).

#include "slam/loop/geometric_loop_detector.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "slam/loop/pose_graph.hpp"

namespace slam::loop {

GeometricLoopDetector::GeometricLoopDetector(const LoopDetectorOptions& drift, const GeometricLoopOptions& options,
                                             const Eigen::Isometry3d& T_body_camera)
    : drift_(drift), options_(options), T_body_camera_(T_body_camera), T_camera_body_(T_body_camera.inverse()) {
  const auto& o = options_;
  if (!(o.max_view_angle_rad > 0) || o.min_inliers < 6 || !(o.min_inlier_fraction >= 0 && o.min_inlier_fraction <= 1) ||
      !(o.max_rmse_m > 0) || !(o.min_eigenvalue >= 0) || !(o.min_structure_fraction >= 0) ||
      o.keyframes_between_loops < 0 || o.icp.max_iterations < 1 || !(o.icp.max_correspondence_end_m > 0) ||
      !(o.icp.max_correspondence_start_m >= o.icp.max_correspondence_end_m) || !(o.icp.rotation_scale_m >= 0) ||
      !(o.icp.huber_m > 0) || o.cloud.grid_step_px < 1 || !(o.cloud.max_depth_m > o.cloud.min_depth_m) ||
      !(drift_.max_correction_floor_m >= 0) || !(drift_.max_correction_fraction >= 0) ||
      !(drift_.max_rotation_correction_rad >= 0) || !T_body_camera.matrix().allFinite() ||
      !(o.floor_align.yaw_step_rad > 0) || !(o.floor_align.fine_step_rad > 0) || !(o.floor_align.yaw_range_rad >= 0)) {
    throw std::invalid_argument("geometric loop detector: options out of range");
  }
}

bool GeometricLoopDetector::has_structure(const DepthCloud* cloud) const {
  return cloud && !cloud->empty() && static_cast<int>(cloud->size()) >= options_.min_inliers &&
         cloud->structure_eigenvalue >= options_.min_structure_fraction * options_.min_eigenvalue;
}

bool GeometricLoopDetector::usable_floor(const FloorPatch* floor) const {
  return floor && !floor->empty() && floor->self_similarity <= options_.floor_align.max_self_similarity;
}

void GeometricLoopDetector::add(map::Id id, api::Time t, const Eigen::Isometry3d& T_world_camera,
                                std::shared_ptr<const DepthCloud> cloud, std::shared_ptr<const FloorPatch> floor) {
  if (!keyframes_.empty() && id <= keyframes_.back().id) {
    throw std::invalid_argument("geometric loop detector: keyframe id " + std::to_string(id) +
                                " not above the previous " + std::to_string(keyframes_.back().id));
  }
  const double path_m =
      keyframes_.empty() ? 0.0 : path_after(keyframes_.back().path_m, keyframes_.back().T_world_camera, T_world_camera);
  // Only clouds with structure are kept: the others could never verify a loop.
  if (!has_structure(cloud.get())) cloud.reset();
  // Only patches of a floor that does not repeat itself within them are kept (the others would
  // align one period off as well).
  if (!usable_floor(floor.get())) floor.reset();
  keyframes_.push_back({id, t, T_world_camera, path_m, std::move(cloud), std::move(floor)});
  ++keyframes_since_loop_;
}

void GeometricLoopDetector::insert(map::Id id, api::Time t, const Eigen::Isometry3d& T_world_camera,
                                   std::shared_ptr<const DepthCloud> cloud, std::shared_ptr<const FloorPatch> floor,
                                   bool loop) {
  add(id, t, T_world_camera, std::move(cloud), std::move(floor));
  if (loop) keyframes_since_loop_ = 0;
}

std::optional<LoopCandidate> GeometricLoopDetector::process(map::Id id, api::Time t,
                                                            const Eigen::Isometry3d& T_world_camera,
                                                            std::shared_ptr<const DepthCloud> cloud,
                                                            std::shared_ptr<const FloorPatch> floor) {
  report_ = {};
  const bool usable = (has_structure(cloud.get()) || usable_floor(floor.get())) && T_world_camera.matrix().allFinite();
  add(id, t, T_world_camera, std::move(cloud), std::move(floor));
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
    if (!(m.cloud && query.cloud) && !(m.floor && query.floor)) continue;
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
  const auto accept = [&](const Stored& m, const Eigen::Isometry3d& T_match_query, int inliers, LoopGeometry geometry) {
    LoopCandidate loop;
    loop.query_id = query.id;
    loop.match_id = m.id;
    loop.matches = inliers;
    loop.inliers = inliers;
    loop.T_match_query = T_match_query;
    loop.geometry = geometry;
    keyframes_since_loop_ = 0;
    report_.rejection = GeometricRejection::kNone;
    return loop;
  };
  for (const Near& n : near) {
    const Stored& m = *n.kf;
    ++report_.candidates;
    // Tracking's (corrected) relative pose: the initial guess, and what the correction is
    // measured against.
    const Eigen::Isometry3d T_tracked = m.T_world_camera.inverse() * T_world_camera;
    if (m.cloud && query.cloud) {
      const IcpResult icp = align_point_to_plane(*query.cloud, *m.cloud, T_tracked, options_.icp);
      const bool fits = icp.converged && icp.inliers >= options_.min_inliers &&
                        icp.inlier_fraction >= options_.min_inlier_fraction && icp.rmse_m <= options_.max_rmse_m;
      if (fits) report_.best_eigenvalue = std::max(report_.best_eigenvalue, icp.min_eigenvalue);
      if (fits && icp.min_eigenvalue >= options_.min_eigenvalue) {
        if (!correction_plausible(drift_, T_tracked.inverse() * icp.T_target_source, query.path_m - m.path_m)) {
          note(GeometricRejection::kImplausible);
          continue;
        }
        return accept(m, icp.T_target_source, icp.inliers, LoopGeometry::kDepthIcp);
      }
      note(fits ? GeometricRejection::kDegenerate : GeometricRejection::kIcp);
    }
    // The floor's texture: the depth fixed no pose (or there is none to compare).
    if (!(m.floor && query.floor)) continue;
    const Eigen::Isometry3d T_tracked_body = T_body_camera_ * T_tracked * T_camera_body_;
    const double guess_yaw = yaw_pitch_roll(T_tracked_body.linear()).x();
    const FloorAlignment aligned = align_floor_patches(*query.floor, *m.floor, guess_yaw, options_.floor_align);
    ++report_.floor_alignments;
    report_.best_floor_correlation = std::max(report_.best_floor_correlation, aligned.correlation);
    if (!aligned.accepted) {
      note(GeometricRejection::kFloorMismatch);
      continue;
    }
    const Eigen::Isometry3d T_match_query = T_camera_body_ * aligned.T_match_query * T_body_camera_;
    if (!correction_plausible(drift_, T_tracked.inverse() * T_match_query, query.path_m - m.path_m)) {
      note(GeometricRejection::kImplausible);
      continue;
    }
    // "Inliers": the floor cells the two patches share.
    return accept(m, T_match_query, aligned.overlap_cells, LoopGeometry::kFloorTexture);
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

std::size_t GeometricLoopDetector::stored_floor_patches() const {
  return static_cast<std::size_t>(
      std::count_if(keyframes_.begin(), keyframes_.end(), [](const Stored& s) { return s.floor != nullptr; }));
}

std::size_t GeometricLoopDetector::stored_bytes() const {
  std::size_t b = 0;
  for (const Stored& s : keyframes_) b += (s.cloud ? s.cloud->bytes() : 0) + (s.floor ? s.floor->bytes() : 0);
  return b;
}

}  // namespace slam::loop
