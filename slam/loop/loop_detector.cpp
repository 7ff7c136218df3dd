// Loop detection (loop_detector.hpp): database query, temporal consistency, PnP verification.

#include "slam/loop/loop_detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>

#include "slam/features/matching.hpp"

namespace slam::loop {

struct LoopDetector::Stored {
  map::Id id = map::kNoId;
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  double path_m = 0.0;  // camera path length from the first keyframe (m)
  std::shared_ptr<const map::FrameFeatures> features;
};

namespace {

// Points further than `off_m` from the plane that holds most of them (3-point RANSAC with
// `threshold_m`, deterministic samples): the structure that breaks a floor's symmetry.
int off_plane_count(const std::vector<Eigen::Vector3d>& points, double threshold_m, double off_m) {
  const std::size_t n = points.size();
  if (n < 3) return 0;
  std::size_t best_support = 0;
  Eigen::Vector3d best_normal = Eigen::Vector3d::UnitZ();
  double best_d = 0.0;
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  const auto next = [&state, n] {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return static_cast<std::size_t>(state % n);
  };
  for (int it = 0; it < 100; ++it) {
    const Eigen::Vector3d& a = points[next()];
    const Eigen::Vector3d& b = points[next()];
    const Eigen::Vector3d& c = points[next()];
    Eigen::Vector3d normal = (b - a).cross(c - a);
    if (normal.norm() < 1e-9) continue;
    normal.normalize();
    const double d = -normal.dot(a);
    std::size_t support = 0;
    for (const auto& p : points) support += std::abs(normal.dot(p) + d) <= threshold_m ? 1 : 0;
    if (support > best_support) {
      best_support = support;
      best_normal = normal;
      best_d = d;
    }
  }
  if (best_support == 0) return static_cast<int>(n);  // degenerate samples only: no plane found
  int off = 0;
  for (const auto& p : points) off += std::abs(best_normal.dot(p) + best_d) > off_m ? 1 : 0;
  return off;
}

}  // namespace

LoopDetector::LoopDetector(std::shared_ptr<const Vocabulary> vocabulary, const api::CameraIntrinsics& camera,
                           const LoopDetectorOptions& options)
    : vocabulary_(std::move(vocabulary)), camera_(camera), options_(options), database_(options.database) {
  if (!vocabulary_ || vocabulary_->empty()) throw std::invalid_argument("loop detector: no vocabulary");
  if (!(camera_.fx > 0 && camera_.fy > 0) || camera_.width <= 0 || camera_.height <= 0) {
    throw std::invalid_argument("loop detector: bad camera intrinsics");
  }
  if (options_.consistency < 1 || options_.island_id_radius < 0 || options_.min_inliers < 4 || options_.relocalization_min_inliers < 4 ||
      options_.ransac_iterations < 1 || !(options_.ransac_reprojection_px > 0) ||
      !(options_.relative_score >= 0 && options_.relative_score <= 1) || !(options_.max_depth_m > options_.min_depth_m)) {
    throw std::invalid_argument("loop detector: options out of range");
  }
}

LoopDetector::~LoopDetector() = default;

std::optional<LoopCandidate> LoopDetector::process(const LoopKeyFrame& keyframe) {
  if (!keyframes_.empty() && keyframe.id <= keyframes_.back().id) {
    throw std::invalid_argument("loop detector: keyframe id " + std::to_string(keyframe.id) +
                                " not above the previous " + std::to_string(keyframes_.back().id));
  }
  BowVector bow;
  if (keyframe.features) bow = vocabulary_->transform(keyframe.features->point_descriptors);
  std::vector<Candidate> candidates = database_.query(bow, keyframe.id, keyframe.t);
  database_.add(keyframe.id, keyframe.t, bow);
  const double path_m =
      keyframes_.empty() ? 0.0
                         : keyframes_.back().path_m +
                               (keyframe.T_world_camera.translation() - keyframes_.back().T_world_camera.translation()).norm();
  keyframes_.push_back({keyframe.id, keyframe.T_world_camera, path_m, keyframe.features});

  if (candidates.empty()) {
    islands_.clear();
    last_rejection_ = LoopRejection::kNoCandidate;
    return std::nullopt;
  }
  const double floor = options_.relative_score * candidates.front().score;
  candidates.erase(std::remove_if(candidates.begin(), candidates.end(),
                                  [&](const Candidate& c) { return c.score < floor; }),
                   candidates.end());

  // Temporal consistency: a candidate continues an island of the previous query when it lies
  // within island_id_radius of it.
  std::vector<Island> next;
  std::vector<const Candidate*> consistent;
  for (const Candidate& c : candidates) {
    int count = 1;
    for (const Island& island : islands_) {
      const map::Id d = c.id > island.center ? c.id - island.center : island.center - c.id;
      if (d <= options_.island_id_radius) count = std::max(count, island.count + 1);
    }
    next.push_back({c.id, count});
    if (count >= options_.consistency) consistent.push_back(&c);
  }
  islands_ = std::move(next);
  if (consistent.empty()) {
    last_rejection_ = LoopRejection::kNotConsistent;
    return std::nullopt;
  }

  // The furthest any candidate got, for last_rejection().
  LoopRejection why = LoopRejection::kTooFewMatches;
  auto note = [&why](LoopRejection r) { why = static_cast<int>(r) > static_cast<int>(why) ? r : why; };
  for (const Candidate* c : consistent) {
    const Stored* it = find(c->id);
    if (!it) continue;
    LoopRejection reason = LoopRejection::kNone;
    auto loop = verify(keyframe, *it, c->score, options_.min_inliers, options_.min_off_plane_inliers, &reason);
    if (!loop) {
      note(reason);
      continue;
    }
    // The correction the loop asks for: PnP's pose of the query in the match's frame against
    // tracking's.
    const Eigen::Isometry3d T_tracked = it->T_world_camera.inverse() * keyframe.T_world_camera;
    const Eigen::Isometry3d correction = T_tracked.inverse() * loop->T_match_query;
    const double travelled_m = keyframes_.back().path_m - it->path_m;
    if (correction.translation().norm() >
            options_.max_correction_floor_m + options_.max_correction_fraction * travelled_m ||
        Eigen::AngleAxisd(correction.linear()).angle() > options_.max_rotation_correction_rad) {
      note(LoopRejection::kImplausible);
      continue;
    }
    islands_.clear();  // a new loop needs a new run of consistent keyframes
    last_rejection_ = LoopRejection::kNone;
    return loop;
  }
  last_rejection_ = why;
  return std::nullopt;
}

void LoopDetector::insert(const LoopKeyFrame& keyframe, BowVector bow) {
  if (!keyframes_.empty() && keyframe.id <= keyframes_.back().id) {
    throw std::invalid_argument("loop detector: keyframe id " + std::to_string(keyframe.id) +
                                " not above the previous " + std::to_string(keyframes_.back().id));
  }
  if (bow.empty() && keyframe.features) bow = vocabulary_->transform(keyframe.features->point_descriptors);
  database_.add(keyframe.id, keyframe.t, std::move(bow));
  const double path_m =
      keyframes_.empty() ? 0.0
                         : keyframes_.back().path_m +
                               (keyframe.T_world_camera.translation() - keyframes_.back().T_world_camera.translation()).norm();
  keyframes_.push_back({keyframe.id, keyframe.T_world_camera, path_m, keyframe.features});
}

void LoopDetector::set_pose(map::Id id, const Eigen::Isometry3d& T_world_camera) {
  const auto it = std::lower_bound(keyframes_.begin(), keyframes_.end(), id,
                                   [](const Stored& s, map::Id key) { return s.id < key; });
  if (it != keyframes_.end() && it->id == id) it->T_world_camera = T_world_camera;
}

const LoopDetector::Stored* LoopDetector::find(map::Id id) const {
  const auto it = std::lower_bound(keyframes_.begin(), keyframes_.end(), id,
                                   [](const Stored& s, map::Id key) { return s.id < key; });
  return it == keyframes_.end() || it->id != id ? nullptr : &*it;
}

std::optional<LoopCandidate> LoopDetector::relocalize(const LoopKeyFrame& frame) const {
  return relocalize(frame, 0, std::numeric_limits<map::Id>::max());
}

std::optional<LoopCandidate> LoopDetector::relocalize(const LoopKeyFrame& frame, map::Id min_id, map::Id max_id) const {
  if (!frame.features) return std::nullopt;
  auto candidates = database_.query(vocabulary_->transform(frame.features->point_descriptors));
  candidates.erase(std::remove_if(candidates.begin(), candidates.end(),
                                  [&](const Candidate& c) { return c.id < min_id || c.id > max_id; }),
                   candidates.end());
  std::optional<LoopCandidate> best;
  for (std::size_t i = 0; i < candidates.size() && i < options_.relocalization_candidates; ++i) {
    const Stored* match = find(candidates[i].id);
    if (!match) continue;
    LoopRejection why = LoopRejection::kNone;
    auto found = verify(frame, *match, candidates[i].score, options_.relocalization_min_inliers,
                        options_.relocalization_min_off_plane_inliers, &why);
    if (found && (!best || found->inliers > best->inliers)) best = found;
  }
  return best;
}

std::optional<LoopCandidate> LoopDetector::verify(const LoopKeyFrame& query, const Stored& match, double score,
                                                 int min_inliers, int min_off_plane, LoopRejection* why) const {
  *why = LoopRejection::kTooFewMatches;
  if (!query.features || !match.features) return std::nullopt;
  const map::FrameFeatures& q = *query.features;
  const map::FrameFeatures& m = *match.features;
  // The 3D side: the match keyframe's points with depth, in its camera frame.
  std::vector<map::Descriptor> descriptors;
  std::vector<cv::Point3d> points;
  for (std::size_t i = 0; i < m.points.size() && i < m.point_descriptors.size(); ++i) {
    const double z = m.points[i].depth_m;
    if (!(z >= options_.min_depth_m && z <= options_.max_depth_m)) continue;
    const Eigen::Vector2d& uv = m.points[i].uv_px;
    points.emplace_back((uv.x() - camera_.cx) / camera_.fx * z, (uv.y() - camera_.cy) / camera_.fy * z, z);
    descriptors.push_back(m.point_descriptors[i]);
  }
  features::MatchOptions mo;
  mo.max_distance = options_.max_hamming;
  mo.ratio = options_.ratio;
  const auto matches = features::match_descriptors(q.point_descriptors, descriptors, mo);
  if (static_cast<int>(matches.size()) < min_inliers) return std::nullopt;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (const auto& mt : matches) {
    object.push_back(points[static_cast<std::size_t>(mt.train_index)]);
    const Eigen::Vector2d& uv = q.points[static_cast<std::size_t>(mt.query_index)].uv_px;
    image.emplace_back(uv.x(), uv.y());
  }
  *why = LoopRejection::kGeometry;
  const cv::Matx33d K(camera_.fx, 0, camera_.cx, 0, camera_.fy, camera_.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  if (!cv::solvePnPRansac(object, image, K, cv::noArray(), rvec, tvec, false, options_.ransac_iterations,
                          static_cast<float>(options_.ransac_reprojection_px), 0.99, inliers, cv::SOLVEPNP_EPNP) ||
      static_cast<int>(inliers.size()) < min_inliers) {
    return std::nullopt;
  }
  // Refine on the inliers, then recount them with the refined pose.
  std::vector<cv::Point3d> in_object;
  std::vector<cv::Point2d> in_image;
  for (int i : inliers) {
    in_object.push_back(object[static_cast<std::size_t>(i)]);
    in_image.push_back(image[static_cast<std::size_t>(i)]);
  }
  cv::solvePnP(in_object, in_image, K, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d T_query_match = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T_query_match.linear()(r, c) = R(r, c);
    T_query_match.translation()[r] = tvec.at<double>(r);
  }
  if (!T_query_match.matrix().allFinite()) return std::nullopt;
  int count = 0;
  std::vector<Eigen::Vector3d> inlier_points;  // in the match's camera frame
  double u_min = 1e9, u_max = -1e9, v_min = 1e9, v_max = -1e9;
  const double th2 = options_.ransac_reprojection_px * options_.ransac_reprojection_px;
  for (std::size_t i = 0; i < object.size(); ++i) {
    const Eigen::Vector3d X = T_query_match * Eigen::Vector3d(object[i].x, object[i].y, object[i].z);
    if (X.z() <= 0) continue;
    const double du = camera_.fx * X.x() / X.z() + camera_.cx - image[i].x;
    const double dv = camera_.fy * X.y() / X.z() + camera_.cy - image[i].y;
    if (du * du + dv * dv > th2) continue;
    ++count;
    inlier_points.emplace_back(object[i].x, object[i].y, object[i].z);
    u_min = std::min(u_min, image[i].x);
    u_max = std::max(u_max, image[i].x);
    v_min = std::min(v_min, image[i].y);
    v_max = std::max(v_max, image[i].y);
  }
  if (count < min_inliers) return std::nullopt;
  const double area = (u_max - u_min) * (v_max - v_min);
  if (area < options_.min_inlier_area_fraction * camera_.width * camera_.height) return std::nullopt;
  if (min_off_plane > 0 &&
      off_plane_count(inlier_points, options_.plane_threshold_m, options_.off_plane_distance_m) < min_off_plane) {
    return std::nullopt;  // one plane only: its texture may repeat (tiles), the pose is ambiguous
  }

  LoopCandidate loop;
  loop.query_id = query.id;
  loop.match_id = match.id;
  loop.score = score;
  loop.matches = static_cast<int>(matches.size());
  loop.inliers = count;
  loop.T_match_query = T_query_match.inverse();
  return loop;
}

}  // namespace slam::loop
