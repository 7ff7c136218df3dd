// Loop detection (loop_detector.hpp): database query, temporal consistency, PnP or essential-matrix
// verification, drift plausibility.

#include "slam/loop/loop_detector.hpp"

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <algorithm>
#include <functional>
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
  api::Time t;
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
  if (options_.consistency < 1 || options_.island_id_radius < 0 || options_.neighbour_consistency < 0 ||
      !(options_.neighbour_agreement_m >= 0) || !(options_.neighbour_agreement_rad >= 0) || options_.min_inliers < 4 ||
      options_.relocalization_min_inliers < 4 || options_.relocalization_prior_min_inliers < 4 ||
      options_.ransac_iterations < 1 || !(options_.ransac_reprojection_px > 0) ||
      !(options_.relative_score >= 0 && options_.relative_score <= 1) || !(options_.max_depth_m > options_.min_depth_m) ||
      !(options_.essential_threshold_px > 0) || !(options_.min_parallax_rad >= 0) || options_.min_scale_points < 1 ||
      !(options_.max_scale_spread >= 0) || !(options_.min_tracked_baseline_m >= 0) ||
      !(options_.max_planar_fraction > 0) || !(options_.max_tracked_baseline_m >= options_.min_tracked_baseline_m)) {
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
                         : path_after(keyframes_.back().path_m, keyframes_.back().T_world_camera, keyframe.T_world_camera);
  keyframes_.push_back({keyframe.id, keyframe.t, keyframe.T_world_camera, path_m, keyframe.features});
  ++keyframes_since_loop_;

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

  // The furthest any candidate got, for last_rejection().
  LoopRejection why = consistent.empty() ? LoopRejection::kNotConsistent : LoopRejection::kTooFewMatches;
  auto note = [&why](LoopRejection r) { why = static_cast<int>(r) > static_cast<int>(why) ? r : why; };
  for (const Candidate* c : consistent) {
    const Stored* it = find(c->id);
    if (!it) continue;
    if (auto loop = verify_plausible(keyframes_.size() - 1, *it, c->score, nullptr, note)) {
      islands_.clear();  // a new loop needs a new run of consistent keyframes
      keyframes_since_loop_ = 0;
      last_rejection_ = LoopRejection::kNone;
      return loop;
    }
  }
  // Geometric instead of temporal consistency (ORB-SLAM3 checks a candidate with the query's
  // covisible keyframes the same way): the best candidates not yet seen by enough consecutive
  // queries are verified, and accepted when the query's previous keyframes also verify against
  // the candidate's neighbourhood with the same correction. A revisit that lasts a keyframe or
  // two (the end of a run, back at its start) is closed this way.
  // Not right after a loop, though: a revisit that goes on closes its next loops by temporal
  // consistency, one per `consistency` keyframes at most, as before.
  if (options_.neighbour_consistency > 0 && keyframes_since_loop_ >= options_.consistency) {
    std::size_t tried = 0;
    for (const Candidate& c : candidates) {
      if (tried >= options_.neighbour_check_candidates) break;
      if (std::find_if(consistent.begin(), consistent.end(), [&](const Candidate* k) { return k->id == c.id; }) !=
          consistent.end()) {
        continue;  // verified above
      }
      ++tried;
      const Stored* it = find(c.id);
      if (!it) continue;
      Eigen::Isometry3d correction;
      auto loop = verify_plausible(keyframes_.size() - 1, *it, c.score, &correction, note);
      if (!loop) continue;
      if (neighbours_agree(c.id, correction)) {
        islands_.clear();
        keyframes_since_loop_ = 0;
        last_rejection_ = LoopRejection::kNone;
        return loop;
      }
    }
  }
  last_rejection_ = why;
  return std::nullopt;
}

std::optional<LoopCandidate> LoopDetector::verify_plausible(std::size_t query_index, const Stored& match, double score,
                                                           Eigen::Isometry3d* correction_out,
                                                           const std::function<void(LoopRejection)>& note) const {
  const Stored& query = keyframes_[query_index];
  LoopKeyFrame q;
  q.id = query.id;
  q.T_world_camera = query.T_world_camera;
  q.features = query.features;
  LoopRejection reason = LoopRejection::kNone;
  const Eigen::Isometry3d T_tracked = match.T_world_camera.inverse() * query.T_world_camera;
  auto loop = verify(q, match, score, options_.min_inliers, options_.min_off_plane_inliers, T_tracked, &reason);
  if (!loop) {
    note(reason);
    return std::nullopt;
  }
  // The correction the loop asks for: the measured pose of the query in the match's frame
  // against tracking's.
  const Eigen::Isometry3d correction = T_tracked.inverse() * loop->T_match_query;
  if (!correction_plausible(options_, correction, query.path_m - match.path_m)) {
    note(LoopRejection::kImplausible);
    return std::nullopt;
  }
  if (correction_out) *correction_out = correction;
  return loop;
}

bool LoopDetector::neighbours_agree(map::Id match_id, const Eigen::Isometry3d& correction) const {
  // The query is keyframes_.back(); its predecessors, newest first.
  const std::size_t n = keyframes_.size();
  const std::size_t previous = std::min<std::size_t>(n - 1, static_cast<std::size_t>(std::max(options_.consistency - 1, 1)));
  int agreeing = 0;
  auto ignore = [](LoopRejection) {};
  for (std::size_t j = 1; j <= previous; ++j) {
    const std::size_t qi = n - 1 - j;
    // Against the match or a keyframe within island_id_radius of it, older than the query's
    // predecessor itself (near in time is no loop).
    for (const Stored& m : keyframes_) {
      if (m.id + options_.island_id_radius < match_id) continue;
      if (m.id > match_id + options_.island_id_radius) break;
      const Stored& p = keyframes_[qi];
      const map::Id id_gap = p.id > m.id ? p.id - m.id : m.id - p.id;
      if (id_gap <= options_.database.min_id_gap ||
          std::abs(static_cast<double>(p.t.ns() - m.t.ns())) < options_.database.min_time_gap_s * 1e9) {
        continue;
      }
      Eigen::Isometry3d c;
      if (!verify_plausible(qi, m, 0.0, &c, ignore)) continue;
      // The same drift seen from a neighbouring keyframe: the corrections agree.
      const Eigen::Isometry3d d = correction.inverse() * c;
      if (d.translation().norm() <= options_.neighbour_agreement_m &&
          Eigen::AngleAxisd(d.linear()).angle() <= options_.neighbour_agreement_rad) {
        ++agreeing;
        break;
      }
    }
    if (agreeing >= options_.neighbour_consistency) return true;
  }
  return false;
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
                         : path_after(keyframes_.back().path_m, keyframes_.back().T_world_camera, keyframe.T_world_camera);
  keyframes_.push_back({keyframe.id, keyframe.t, keyframe.T_world_camera, path_m, keyframe.features});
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

double path_after(double previous_path_m, const Eigen::Isometry3d& T_world_previous,
                  const Eigen::Isometry3d& T_world_camera) {
  const double step_m = (T_world_camera.translation() - T_world_previous.translation()).norm();
  return previous_path_m + (std::isfinite(step_m) ? step_m : 0.0);
}

double max_correction_m(const LoopDetectorOptions& o, double travelled_m) {
  return std::min(o.max_correction_floor_m + o.max_correction_fraction * travelled_m, o.max_correction_cap_m);
}

bool offset_within(const Eigen::Isometry3d& offset, double max_distance_m, double max_rotation_rad) {
  // Written to refuse NaN.
  return offset.translation().norm() <= max_distance_m && Eigen::AngleAxisd(offset.linear()).angle() <= max_rotation_rad;
}

bool correction_plausible(const LoopDetectorOptions& o, const Eigen::Isometry3d& correction, double travelled_m) {
  return offset_within(correction, max_correction_m(o, travelled_m), o.max_rotation_correction_rad);
}

int count_off_plane_points(const std::vector<Eigen::Vector3d>& points, double plane_threshold_m,
                           double off_plane_distance_m) {
  return off_plane_count(points, plane_threshold_m, off_plane_distance_m);
}

std::optional<LoopCandidate> LoopDetector::relocalize(const LoopKeyFrame& frame) const {
  return relocalize_near(frame, nullptr, 0, std::numeric_limits<map::Id>::max());
}

std::optional<LoopCandidate> LoopDetector::relocalize(const LoopKeyFrame& frame, map::Id min_id, map::Id max_id) const {
  return relocalize_near(frame, nullptr, min_id, max_id);
}

std::optional<LoopCandidate> LoopDetector::relocalize(const LoopKeyFrame& frame, const RelocalizationPrior& prior) const {
  return relocalize_near(frame, &prior, 0, std::numeric_limits<map::Id>::max());
}

std::optional<LoopCandidate> LoopDetector::relocalize(const LoopKeyFrame& frame, map::Id min_id, map::Id max_id,
                                                     const RelocalizationPrior& prior) const {
  return relocalize_near(frame, &prior, min_id, max_id);
}

std::optional<LoopCandidate> LoopDetector::relocalize_near(const LoopKeyFrame& frame, const RelocalizationPrior* prior,
                                                          map::Id min_id, map::Id max_id) const {
  if (!frame.features) return std::nullopt;
  auto candidates = database_.query(vocabulary_->transform(frame.features->point_descriptors));
  candidates.erase(std::remove_if(candidates.begin(), candidates.end(),
                                  [&](const Candidate& c) { return c.id < min_id || c.id > max_id; }),
                   candidates.end());
  if (prior) {
    // Only the keyframes that could see what the prior's camera sees (written to refuse NaN).
    const Eigen::Vector3d axis = prior->T_world_camera.linear().col(2);
    candidates.erase(std::remove_if(candidates.begin(), candidates.end(),
                                    [&](const Candidate& c) {
                                      const Stored* kf = find(c.id);
                                      if (!kf) return true;
                                      const double d = (kf->T_world_camera.translation() -
                                                        prior->T_world_camera.translation()).norm();
                                      const double cos_axis = axis.dot(kf->T_world_camera.linear().col(2));
                                      return !(d <= prior->max_keyframe_distance_m) ||
                                             !(cos_axis >= std::cos(prior->max_keyframe_angle_rad));
                                    }),
                     candidates.end());
  }
  std::optional<LoopCandidate> best;
  for (std::size_t i = 0; i < candidates.size() && i < options_.relocalization_candidates; ++i) {
    const Stored* match = find(candidates[i].id);
    if (!match) continue;
    LoopRejection why = LoopRejection::kNone;
    std::optional<Eigen::Isometry3d> T_match_query_prior;
    if (prior) T_match_query_prior = match->T_world_camera.inverse() * prior->T_world_camera;
    auto found = verify(frame, *match, candidates[i].score,
                        prior ? options_.relocalization_prior_min_inliers : options_.relocalization_min_inliers,
                        // A prior tells look-alike places apart as the off-plane rule would.
                        prior ? 0 : options_.relocalization_min_off_plane_inliers, T_match_query_prior, &why, prior);
    if (!found) continue;
    if (prior) {
      const Eigen::Isometry3d off = prior->T_world_camera.inverse() * match->T_world_camera * found->T_match_query;
      if (!offset_within(off, prior->max_distance_m, prior->max_rotation_rad)) continue;
    }
    if (!best || found->inliers > best->inliers) best = found;
  }
  if (prior) {
    auto local = relocalize_local_map(frame, *prior, min_id, max_id);
    if (local && (!best || local->inliers > best->inliers)) best = local;
  }
  return best;
}

namespace {

bool finite_uv(const map::KeyPointObs& p) { return std::isfinite(p.uv_px.x()) && std::isfinite(p.uv_px.y()); }

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Bounding box area (px^2) of a set of pixels.
double box_area(const std::vector<cv::Point2d>& uv) {
  if (uv.empty()) return 0.0;
  double u0 = uv[0].x, u1 = uv[0].x, v0 = uv[0].y, v1 = uv[0].y;
  for (const auto& p : uv) {
    u0 = std::min(u0, p.x);
    u1 = std::max(u1, p.x);
    v0 = std::min(v0, p.y);
    v1 = std::max(v1, p.y);
  }
  return (u1 - u0) * (v1 - v0);
}

std::vector<features::Match> guided_matches(const map::FrameFeatures& q, const std::vector<std::size_t>& query_index,
                                            const std::vector<map::Descriptor>& query_descriptors,
                                            const std::vector<cv::Point3d>& points,
                                            const std::vector<map::Descriptor>& descriptors,
                                            const Eigen::Isometry3d& T_query_match,
                                            const LoopDetector::RelocalizationPrior& bounds,
                                            const api::CameraIntrinsics& camera_, const LoopDetectorOptions& options_) {
  // Each point where the prior puts it in the query, give or take what the bounds allow: a
  // translation error e moves a point at depth z by up to f e / z, a rotation error r by about
  // f r (px). Within that window the best descriptor (Hamming, with the ratio test among the
  // window's keypoints). On a floor whose texture repeats every 1.2 m, the window holds one
  // copy of a pattern, not several: the prior chooses the place, the image measures it.
  std::vector<features::Match> out;
  const double f = std::max(camera_.fx, camera_.fy);
  std::vector<int> best_for_query(query_descriptors.size(), -1), best_distance(query_descriptors.size(), 1 << 30);
  for (std::size_t j = 0; j < points.size(); ++j) {
    const Eigen::Vector3d X = T_query_match * Eigen::Vector3d(points[j].x, points[j].y, points[j].z);
    if (!(X.z() > options_.min_depth_m)) continue;
    const double u = camera_.fx * X.x() / X.z() + camera_.cx, v = camera_.fy * X.y() / X.z() + camera_.cy;
    const double r = f * (bounds.max_distance_m / X.z() + bounds.max_rotation_rad) + 2.0 * options_.ransac_reprojection_px;
    int best = -1, d1 = 1 << 30, d2 = 1 << 30;
    for (std::size_t i = 0; i < query_index.size(); ++i) {
      const Eigen::Vector2d& uv = q.points[query_index[i]].uv_px;
      const double du = uv.x() - u, dv = uv.y() - v;
      if (du * du + dv * dv > r * r) continue;
      const int d = features::hamming_distance(descriptors[j], query_descriptors[i]);
      if (d < d1) {
        d2 = d1;
        d1 = d;
        best = static_cast<int>(i);
      } else if (d < d2) {
        d2 = d;
      }
    }
    if (best < 0 || d1 > options_.max_hamming || !(d1 < options_.ratio * d2)) continue;
    // One point per query keypoint: the closest descriptor wins.
    if (d1 < best_distance[static_cast<std::size_t>(best)]) {
      best_distance[static_cast<std::size_t>(best)] = d1;
      best_for_query[static_cast<std::size_t>(best)] = static_cast<int>(j);
    }
  }
  for (std::size_t i = 0; i < best_for_query.size(); ++i) {
    if (best_for_query[i] < 0) continue;
    features::Match m;
    m.query_index = static_cast<int>(i);
    m.train_index = best_for_query[i];
    m.distance = best_distance[i];
    out.push_back(m);
  }
  return out;
}

// EPnP RANSAC of `object` (3D, any frame X) on `image` (px), an iterative refinement on its
// inliers, and the inliers recounted under the refined pose: T_query_X, the inlier mask and the
// inliers' bounding box area (px^2). None when RANSAC fails, fewer than min_inliers remain, or
// OpenCV refuses degenerate input.
struct PnPSolution {
  Eigen::Isometry3d T_query_x = Eigen::Isometry3d::Identity();
  std::vector<bool> inlier;
  int inliers = 0;
  double area_px2 = 0.0;
};

std::optional<PnPSolution> solve_pnp(const std::vector<cv::Point3d>& object, const std::vector<cv::Point2d>& image,
                                     int min_inliers, const api::CameraIntrinsics& camera,
                                     const LoopDetectorOptions& options) {
  const cv::Matx33d K(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  try {
    if (!cv::solvePnPRansac(object, image, K, cv::noArray(), rvec, tvec, false, options.ransac_iterations,
                            static_cast<float>(options.ransac_reprojection_px), 0.99, inliers, cv::SOLVEPNP_EPNP) ||
        static_cast<int>(inliers.size()) < min_inliers) {
      return std::nullopt;
    }
  } catch (const cv::Exception&) {
    return std::nullopt;  // degenerate input OpenCV refuses
  }
  std::vector<cv::Point3d> in_object;
  std::vector<cv::Point2d> in_image;
  for (int i : inliers) {
    in_object.push_back(object[static_cast<std::size_t>(i)]);
    in_image.push_back(image[static_cast<std::size_t>(i)]);
  }
  cv::Matx33d R;
  try {
    cv::solvePnP(in_object, in_image, K, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
    cv::Rodrigues(rvec, R);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
  PnPSolution out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.T_query_x.linear()(r, c) = R(r, c);
    out.T_query_x.translation()[r] = tvec.at<double>(r);
  }
  if (!out.T_query_x.matrix().allFinite()) return std::nullopt;
  out.inlier.assign(object.size(), false);
  double u_min = 1e9, u_max = -1e9, v_min = 1e9, v_max = -1e9;
  const double th2 = options.ransac_reprojection_px * options.ransac_reprojection_px;
  for (std::size_t i = 0; i < object.size(); ++i) {
    const Eigen::Vector3d X = out.T_query_x * Eigen::Vector3d(object[i].x, object[i].y, object[i].z);
    if (X.z() <= 0) continue;
    const double du = camera.fx * X.x() / X.z() + camera.cx - image[i].x;
    const double dv = camera.fy * X.y() / X.z() + camera.cy - image[i].y;
    if (du * du + dv * dv > th2) continue;
    out.inlier[i] = true;
    ++out.inliers;
    u_min = std::min(u_min, image[i].x);
    u_max = std::max(u_max, image[i].x);
    v_min = std::min(v_min, image[i].y);
    v_max = std::max(v_max, image[i].y);
  }
  if (out.inliers < min_inliers) return std::nullopt;
  out.area_px2 = (u_max - u_min) * (v_max - v_min);
  return out;
}

}  // namespace

std::optional<LoopCandidate> LoopDetector::verify(const LoopKeyFrame& query, const Stored& match, double score,
                                                 int min_inliers, int min_off_plane,
                                                 const std::optional<Eigen::Isometry3d>& T_match_query_tracked,
                                                 LoopRejection* why, const RelocalizationPrior* guide) const {
  *why = LoopRejection::kTooFewMatches;
  if (!query.features || !match.features) return std::nullopt;
  const map::FrameFeatures& q = *query.features;
  const map::FrameFeatures& m = *match.features;
  // Points and descriptors are index-aligned; a keyframe where they are not is read as far as
  // both go, and keypoints that are not finite are left out.
  const std::size_t n_query = std::min(q.points.size(), q.point_descriptors.size());
  std::vector<map::Descriptor> query_descriptors;
  std::vector<std::size_t> query_index;
  for (std::size_t i = 0; i < n_query; ++i) {
    if (!finite_uv(q.points[i])) continue;
    query_descriptors.push_back(q.point_descriptors[i]);
    query_index.push_back(i);
  }
  // The 3D side: the match keyframe's points with depth, in its camera frame.
  std::vector<map::Descriptor> descriptors;
  std::vector<cv::Point3d> points;
  for (std::size_t i = 0; i < m.points.size() && i < m.point_descriptors.size(); ++i) {
    const double z = m.points[i].depth_m;
    if (!(z >= options_.min_depth_m && z <= options_.max_depth_m) || !finite_uv(m.points[i])) continue;
    const Eigen::Vector2d& uv = m.points[i].uv_px;
    points.emplace_back((uv.x() - camera_.cx) / camera_.fx * z, (uv.y() - camera_.cy) / camera_.fy * z, z);
    descriptors.push_back(m.point_descriptors[i]);
  }
  features::MatchOptions mo;
  mo.max_distance = options_.max_hamming;
  mo.ratio = options_.ratio;
  const auto matches = guide && T_match_query_tracked
                           ? guided_matches(q, query_index, query_descriptors, points, descriptors,
                                            T_match_query_tracked->inverse(), *guide, camera_, options_)
                           : features::match_descriptors(query_descriptors, descriptors, mo);
  if (static_cast<int>(matches.size()) < min_inliers) {
    // Too few depth-backed points for PnP: the essential matrix needs no depth. Not when a
    // prior guided the matching and the keyframe had the depth: the essential matrix matches
    // without the prior's window, and on a repeating floor it finds the look-alike a period
    // away (in_ge_quad: 2.4 m), which the prior then refuses while the right place waits.
    if (!options_.essential_fallback || (guide && static_cast<int>(points.size()) >= min_inliers)) {
      return std::nullopt;
    }
    auto loop = verify_essential(query, match, min_inliers, T_match_query_tracked, why);
    if (loop) loop->score = score;
    return loop;
  }
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (const auto& mt : matches) {
    object.push_back(points[static_cast<std::size_t>(mt.train_index)]);
    const Eigen::Vector2d& uv = q.points[query_index[static_cast<std::size_t>(mt.query_index)]].uv_px;
    image.emplace_back(uv.x(), uv.y());
  }
  *why = LoopRejection::kGeometry;
  const auto pnp = solve_pnp(object, image, min_inliers, camera_, options_);
  if (!pnp) return std::nullopt;
  const Eigen::Isometry3d& T_query_match = pnp->T_query_x;
  const int count = pnp->inliers;
  if (pnp->area_px2 < options_.min_inlier_area_fraction * camera_.width * camera_.height) return std::nullopt;
  if (min_off_plane > 0) {
    std::vector<Eigen::Vector3d> inlier_points;  // in the match's camera frame
    for (std::size_t i = 0; i < object.size(); ++i) {
      if (pnp->inlier[i]) inlier_points.emplace_back(object[i].x, object[i].y, object[i].z);
    }
    if (off_plane_count(inlier_points, options_.plane_threshold_m, options_.off_plane_distance_m) < min_off_plane) {
      return std::nullopt;  // one plane only: its texture may repeat (tiles), the pose is ambiguous
    }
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

std::optional<LoopCandidate> LoopDetector::relocalize_local_map(const LoopKeyFrame& frame,
                                                                const RelocalizationPrior& prior, map::Id min_id,
                                                                map::Id max_id) const {
  if (options_.relocalization_local_keyframes == 0 || !frame.features) return std::nullopt;
  // The keyframes that could see what the prior's camera sees, nearest first (written to refuse
  // NaN).
  const Eigen::Vector3d axis = prior.T_world_camera.linear().col(2);
  std::vector<std::pair<double, const Stored*>> near;
  for (const Stored& kf : keyframes_) {
    if (kf.id < min_id || kf.id > max_id || !kf.features) continue;
    const double d = (kf.T_world_camera.translation() - prior.T_world_camera.translation()).norm();
    const double cos_axis = axis.dot(kf.T_world_camera.linear().col(2));
    if (d <= prior.max_keyframe_distance_m && cos_axis >= std::cos(prior.max_keyframe_angle_rad)) {
      near.emplace_back(d, &kf);
    }
  }
  if (near.empty()) return std::nullopt;
  std::sort(near.begin(), near.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  if (near.size() > options_.relocalization_local_keyframes) near.resize(options_.relocalization_local_keyframes);
  // Their depth-backed points in the world frame, each with the keyframe it came from.
  std::vector<cv::Point3d> points;
  std::vector<map::Descriptor> descriptors;
  std::vector<std::size_t> source;  // index into near
  for (std::size_t k = 0; k < near.size(); ++k) {
    const Stored& kf = *near[k].second;
    const map::FrameFeatures& m = *kf.features;
    for (std::size_t i = 0; i < m.points.size() && i < m.point_descriptors.size(); ++i) {
      const double z = m.points[i].depth_m;
      if (!(z >= options_.min_depth_m && z <= options_.max_depth_m) || !finite_uv(m.points[i])) continue;
      const Eigen::Vector2d& uv = m.points[i].uv_px;
      const Eigen::Vector3d X =
          kf.T_world_camera * Eigen::Vector3d((uv.x() - camera_.cx) / camera_.fx * z, (uv.y() - camera_.cy) / camera_.fy * z, z);
      points.emplace_back(X.x(), X.y(), X.z());
      descriptors.push_back(m.point_descriptors[i]);
      source.push_back(k);
    }
  }
  const map::FrameFeatures& q = *frame.features;
  std::vector<map::Descriptor> query_descriptors;
  std::vector<std::size_t> query_index;
  for (std::size_t i = 0; i < q.points.size() && i < q.point_descriptors.size(); ++i) {
    if (!finite_uv(q.points[i])) continue;
    query_descriptors.push_back(q.point_descriptors[i]);
    query_index.push_back(i);
  }
  // The search window, not the bounds: the union holds several views of each place, and a
  // wide window would let one query keypoint choose among them and their look-alikes.
  RelocalizationPrior window = prior;
  window.max_distance_m = prior.search_distance_m;
  window.max_rotation_rad = prior.search_rotation_rad;
  const int min_inliers = options_.relocalization_prior_min_inliers;
  // Matching and PnP from a pose T_query_world with a window; the matches are kept.
  std::vector<features::Match> matches;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  std::vector<std::size_t> object_source;
  const auto match_and_solve = [&](const Eigen::Isometry3d& T_query_world, const RelocalizationPrior& win) {
    matches = guided_matches(q, query_index, query_descriptors, points, descriptors, T_query_world, win, camera_, options_);
    object.clear();
    image.clear();
    object_source.clear();
    if (static_cast<int>(matches.size()) < min_inliers) return std::optional<PnPSolution>{};
    for (const auto& mt : matches) {
      object.push_back(points[static_cast<std::size_t>(mt.train_index)]);
      object_source.push_back(source[static_cast<std::size_t>(mt.train_index)]);
      const Eigen::Vector2d& uv = q.points[query_index[static_cast<std::size_t>(mt.query_index)]].uv_px;
      image.emplace_back(uv.x(), uv.y());
    }
    auto found = solve_pnp(object, image, min_inliers, camera_, options_);
    if (found && found->area_px2 < options_.min_inlier_area_fraction * camera_.width * camera_.height) return std::optional<PnPSolution>{};
    return found;
  };
  auto pnp = match_and_solve(prior.T_world_camera.inverse(), window);
  if (!pnp) return std::nullopt;
  {
    // Matched again from PnP's pose in a window of a few centimetres (ORB-SLAM3 searches the
    // local map again with the first pose): more matches, a better pose, when there are.
    RelocalizationPrior fine = prior;
    fine.max_distance_m = std::min(0.03, prior.search_distance_m);
    fine.max_rotation_rad = std::min(0.01, prior.search_rotation_rad);
    const auto first_matches = matches;
    const auto first_object = object;
    const auto first_source = object_source;
    auto again = match_and_solve(pnp->T_query_x, fine);
    if (again && again->inliers > pnp->inliers) {
      pnp = std::move(again);
    } else {
      matches = first_matches;
      object = first_object;
      object_source = first_source;
    }
  }
  const Eigen::Isometry3d T_world_query = pnp->T_query_x.inverse();
  if (!offset_within(prior.T_world_camera.inverse() * T_world_query, prior.max_distance_m, prior.max_rotation_rad)) {
    return std::nullopt;
  }
  std::vector<int> per_keyframe(near.size(), 0);
  for (std::size_t i = 0; i < object.size(); ++i) per_keyframe[object_source[i]] += pnp->inlier[i] ? 1 : 0;
  const std::size_t best =
      static_cast<std::size_t>(std::max_element(per_keyframe.begin(), per_keyframe.end()) - per_keyframe.begin());
  const Stored& match = *near[best].second;
  LoopCandidate loop;
  loop.query_id = frame.id;
  loop.match_id = match.id;
  loop.matches = static_cast<int>(matches.size());
  loop.inliers = pnp->inliers;
  loop.T_match_query = match.T_world_camera.inverse() * T_world_query;
  return loop;
}

std::optional<LoopCandidate> LoopDetector::verify_essential(
    const LoopKeyFrame& query, const Stored& match, int min_inliers,
    const std::optional<Eigen::Isometry3d>& T_match_query_tracked, LoopRejection* why) const {
  *why = LoopRejection::kTooFewMatches;
  const map::FrameFeatures& q = *query.features;
  const map::FrameFeatures& m = *match.features;
  // Every finite keypoint of both keyframes, depth or not.
  std::vector<map::Descriptor> qd, md;
  std::vector<std::size_t> qi, mi;
  for (std::size_t i = 0; i < q.points.size() && i < q.point_descriptors.size(); ++i) {
    if (finite_uv(q.points[i])) {
      qd.push_back(q.point_descriptors[i]);
      qi.push_back(i);
    }
  }
  for (std::size_t i = 0; i < m.points.size() && i < m.point_descriptors.size(); ++i) {
    if (finite_uv(m.points[i])) {
      md.push_back(m.point_descriptors[i]);
      mi.push_back(i);
    }
  }
  features::MatchOptions mo;
  mo.max_distance = options_.max_hamming;
  mo.ratio = options_.ratio;
  const auto matches = features::match_descriptors(qd, md, mo);
  if (static_cast<int>(matches.size()) < std::max(min_inliers, 5)) return std::nullopt;
  *why = LoopRejection::kGeometry;

  // Normalized coordinates: match keyframe = first camera, query = second, so recoverPose's
  // (R, t) is T_query_match (x_query = R x_match + t, |t| = 1).
  std::vector<const map::KeyPointObs*> kq, km;
  std::vector<cv::Point2d> nq, nm;
  auto normalized = [&](const Eigen::Vector2d& uv) {
    return cv::Point2d((uv.x() - camera_.cx) / camera_.fx, (uv.y() - camera_.cy) / camera_.fy);
  };
  for (const auto& mt : matches) {
    kq.push_back(&q.points[qi[static_cast<std::size_t>(mt.query_index)]]);
    km.push_back(&m.points[mi[static_cast<std::size_t>(mt.train_index)]]);
    nq.push_back(normalized(kq.back()->uv_px));
    nm.push_back(normalized(km.back()->uv_px));
  }
  const double f = 0.5 * (camera_.fx + camera_.fy);
  const double threshold = options_.essential_threshold_px / f;  // normalized units
  cv::Mat mask;
  cv::Mat E;
  try {
    E = cv::findEssentialMat(nm, nq, 1.0, cv::Point2d(0, 0), cv::RANSAC, 0.999, threshold, mask);
  } catch (const cv::Exception&) {
    return std::nullopt;  // degenerate input OpenCV refuses
  }
  if (E.rows < 3 || E.cols != 3 || mask.empty()) return std::nullopt;
  E = E.rowRange(0, 3).clone();
  cv::Mat R_cv, t_cv;
  int good = 0;
  try {
    good = cv::recoverPose(E, nm, nq, R_cv, t_cv, 1.0, cv::Point2d(0, 0), mask);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
  if (good < min_inliers) return std::nullopt;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = R_cv.at<double>(r, c);
    t[r] = t_cv.at<double>(r);
  }
  if (!R.allFinite() || !t.allFinite() || !(t.norm() > 0.5)) return std::nullopt;
  t.normalize();

  // Triangulate the inliers (midpoint of the two rays, match frame, unit baseline); keep those in
  // front of both cameras and within the threshold in both images.
  const Eigen::Vector3d c_query = -R.transpose() * t;  // the query camera's centre, match frame
  std::vector<int> kept;
  std::vector<Eigen::Vector3d> X;
  std::vector<double> angles;
  std::vector<cv::Point2d> uv_q, uv_m;
  std::vector<Eigen::Vector3d> rays_m, rays_q;
  for (int i = 0; i < mask.rows; ++i) {
    if (!mask.at<std::uint8_t>(i)) continue;
    const std::size_t k = static_cast<std::size_t>(i);
    const Eigen::Vector3d a(nm[k].x, nm[k].y, 1.0);                        // ray from the origin
    const Eigen::Vector3d b = R.transpose() * Eigen::Vector3d(nq[k].x, nq[k].y, 1.0);  // from c_query
    // Closest points c1 = s a, c2 = c_query + u b.
    const Eigen::Matrix<double, 3, 2> A = (Eigen::Matrix<double, 3, 2>() << a, -b).finished();
    const Eigen::Matrix2d AtA = A.transpose() * A;
    if (std::abs(AtA.determinant()) < 1e-12) continue;  // parallel rays
    const Eigen::Vector2d su = AtA.ldlt().solve(A.transpose() * c_query);
    if (!(su[0] > 0 && su[1] > 0)) continue;
    const Eigen::Vector3d P = 0.5 * (su[0] * a + c_query + su[1] * b);
    const Eigen::Vector3d Pq = R * P + t;
    if (!(P.z() > 0 && Pq.z() > 0) || !P.allFinite()) continue;
    const double em = std::hypot(P.x() / P.z() - nm[k].x, P.y() / P.z() - nm[k].y);
    const double eq = std::hypot(Pq.x() / Pq.z() - nq[k].x, Pq.y() / Pq.z() - nq[k].y);
    if (em > 2 * threshold || eq > 2 * threshold) continue;
    kept.push_back(i);
    X.push_back(P);
    angles.push_back(std::acos(std::clamp(P.normalized().dot((P - c_query).normalized()), -1.0, 1.0)));
    uv_q.emplace_back(kq[k]->uv_px.x(), kq[k]->uv_px.y());
    uv_m.emplace_back(km[k]->uv_px.x(), km[k]->uv_px.y());
    rays_m.push_back(a.normalized());
    rays_q.push_back(Eigen::Vector3d(nq[k].x, nq[k].y, 1.0).normalized());
  }
  if (static_cast<int>(kept.size()) < min_inliers) return std::nullopt;
  // Clustered inliers (in either image) are degenerate, as for PnP.
  const double min_area = options_.min_inlier_area_fraction * camera_.width * camera_.height;
  if (box_area(uv_q) < min_area || box_area(uv_m) < min_area) return std::nullopt;
  // Parallax: the median triangulation angle, and a pure rotation must not explain the matches
  // (then any translation fits the epipolar constraint and the essential matrix is arbitrary).
  // recoverPose already drops points triangulated beyond 50 baselines (its distanceThresh), a
  // parallax floor of about 0.02 rad by itself: on the tests' pure rotations and 1-3 cm
  // baselines that is what refuses them; these two checks are the second guard.
  const double parallax = median(angles);
  if (!(parallax >= options_.min_parallax_rad)) return std::nullopt;
  {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    for (std::size_t k = 0; k < rays_m.size(); ++k) H += rays_q[k] * rays_m[k].transpose();
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
    D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
    const Eigen::Matrix3d R_only = svd.matrixU() * D * svd.matrixV().transpose();
    std::vector<double> residual;
    for (std::size_t k = 0; k < rays_m.size(); ++k) {
      residual.push_back(std::acos(std::clamp(rays_q[k].dot(R_only * rays_m[k]), -1.0, 1.0)));
    }
    if (median(residual) < 0.5 * options_.min_parallax_rad) return std::nullopt;
  }

  // A (nearly) planar scene: the essential matrix of points on one plane is ambiguous (two
  // decompositions fit; the tilted camera mostly sees the floor), so when one homography
  // explains most of the inliers the candidate is refused.
  {
    std::vector<cv::Point2d> hm, hq;
    for (int i : kept) {
      hm.push_back(nm[static_cast<std::size_t>(i)]);
      hq.push_back(nq[static_cast<std::size_t>(i)]);
    }
    cv::Mat h_mask;
    cv::Mat H;
    try {
      H = cv::findHomography(hm, hq, cv::RANSAC, 2 * threshold, h_mask, 2000, 0.999);
    } catch (const cv::Exception&) {
      return std::nullopt;
    }
    if (!H.empty() && cv::countNonZero(h_mask) >= options_.max_planar_fraction * static_cast<double>(kept.size())) {
      return std::nullopt;
    }
  }

  // The translation's length: measured depth where there is some, else tracking's baseline.
  std::vector<double> ratios;
  auto in_range = [&](double z) { return z >= options_.min_depth_m && z <= options_.max_depth_m; };
  for (std::size_t j = 0; j < kept.size(); ++j) {
    const std::size_t k = static_cast<std::size_t>(kept[j]);
    if (in_range(km[k]->depth_m)) ratios.push_back(km[k]->depth_m / X[j].z());
    const double zq = (R * X[j] + t).z();
    if (in_range(kq[k]->depth_m)) ratios.push_back(kq[k]->depth_m / zq);
  }
  double scale = 0.0;
  LoopGeometry geometry = LoopGeometry::kEssentialDepthScale;
  if (static_cast<int>(ratios.size()) >= options_.min_scale_points) {
    scale = median(ratios);
    std::vector<double> deviation;
    for (double r : ratios) deviation.push_back(std::abs(r - scale));
    if (!(scale > 0) || median(deviation) > options_.max_scale_spread * scale) return std::nullopt;
  } else if (T_match_query_tracked) {
    scale = T_match_query_tracked->translation().norm();
    geometry = LoopGeometry::kEssentialTrackedScale;
    // Tracking's length says nothing of the place: a look-alike along the direction of travel
    // (identical rooms in a row) gets the tracked length and the right direction and passes the
    // drift check. A revisit seen from nearly the same viewpoint is short; long ones are refused.
    if (!(scale >= options_.min_tracked_baseline_m) || !(scale <= options_.max_tracked_baseline_m)) return std::nullopt;
  } else {
    return std::nullopt;  // no metric scale
  }

  Eigen::Isometry3d T_query_match = Eigen::Isometry3d::Identity();
  T_query_match.linear() = R;
  T_query_match.translation() = scale * t;
  if (!T_query_match.matrix().allFinite()) return std::nullopt;
  LoopCandidate loop;
  loop.query_id = query.id;
  loop.match_id = match.id;
  loop.matches = static_cast<int>(matches.size());
  loop.inliers = static_cast<int>(kept.size());
  loop.T_match_query = T_query_match.inverse();
  loop.geometry = geometry;
  loop.parallax_rad = parallax;
  return loop;
}

}  // namespace slam::loop
