#include "slam/eval/rpe.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "internal.hpp"
#include "slam/eval/association.hpp"
#include "slam/eval/error.hpp"
#include "slam/geometry/se3.hpp"

namespace slam::eval {
namespace {

geometry::SE3 to_se3(const api::StampedPose& pose) {
  const Eigen::Quaterniond q(pose.q_xyzw[3], pose.q_xyzw[0], pose.q_xyzw[1], pose.q_xyzw[2]);
  return geometry::SE3(q, pose.p);
}

/// evaluate_rpe.py's ominus(a, b) = inv(a) * b.
geometry::SE3 ominus(const geometry::SE3& a, const geometry::SE3& b) { return a.inverse() * b; }

/// Twice numpy.median of the consecutive differences, exactly, in ns.
std::int64_t twice_median_interval_ns(std::span<const api::Time> stamps) {
  std::vector<std::int64_t> d;
  d.reserve(stamps.size() - 1);
  for (std::size_t i = 1; i < stamps.size(); ++i) d.push_back(stamps[i].ns() - stamps[i - 1].ns());
  std::sort(d.begin(), d.end());
  const std::size_t mid = d.size() / 2;
  return d.size() % 2 == 1 ? 2 * d[mid] : d[mid - 1] + d[mid];
}

std::int64_t abs_ns(std::int64_t v) { return v < 0 ? -v : v; }

}  // namespace

RpeResult evaluate_rpe(std::span<const api::StampedPose> gt, std::span<const api::StampedPose> est,
                       const RpeOptions& options) {
  const std::int64_t delta_ns = internal::duration_ns("RPE delta", options.delta_s, true);
  const std::int64_t offset_ns = internal::duration_ns("time offset", options.offset_s, false);
  internal::check_scale(options.scale);
  if (gt.size() < 2) throw EvalError("RPE needs at least 2 ground-truth poses");
  if (est.size() < 2) throw EvalError("RPE needs at least 2 estimate poses");
  const std::vector<api::Time> gt_stamps = stamps_of(gt);
  const std::vector<api::Time> est_stamps = stamps_of(est);
  internal::check_strictly_increasing(gt_stamps, "ground-truth");
  internal::check_strictly_increasing(est_stamps, "estimate");

  RpeResult result;
  result.options = options;
  const std::int64_t gt_max_diff_ns = twice_median_interval_ns(gt_stamps);
  result.gt_max_time_difference_s = static_cast<double>(gt_max_diff_ns) * 1e-9;

  const std::size_t last = est.size() - 1;
  std::size_t self_pairs = 0;
  std::size_t far_from_gt = 0;
  std::vector<double> trans;
  std::vector<double> rot_deg;
  for (std::size_t i = 0; i < est.size(); ++i) {
    const std::size_t j =
        closest_index(est_stamps, api::Time::from_ns(est_stamps[i].ns() + delta_ns));
    if (j == last) continue;  // as the script: the pose nearest t_i + delta is the last one
    if (j == i) {             // deviation: the script would count a zero error here
      ++self_pairs;
      continue;
    }
    const api::Time want0 = api::Time::from_ns(est_stamps[i].ns() + offset_ns);
    const api::Time want1 = api::Time::from_ns(est_stamps[j].ns() + offset_ns);
    const std::size_t g0 = closest_index(gt_stamps, want0);
    const std::size_t g1 = closest_index(gt_stamps, want1);
    if (abs_ns(gt_stamps[g0].ns() - want0.ns()) > gt_max_diff_ns ||
        abs_ns(gt_stamps[g1].ns() - want1.ns()) > gt_max_diff_ns) {
      ++far_from_gt;
      continue;
    }
    // error44 = ominus(scale(ominus(est_j, est_i), s), ominus(gt_j, gt_i)), as the script.
    geometry::SE3 rel_est = ominus(to_se3(est[j]), to_se3(est[i]));
    rel_est = geometry::SE3(rel_est.so3(), options.scale * rel_est.translation());
    const geometry::SE3 rel_gt = ominus(to_se3(gt[g1]), to_se3(gt[g0]));
    const geometry::SE3 error = ominus(rel_est, rel_gt);
    // The angle of the rotation; the script's arccos((trace - 1) / 2) in a form that keeps its
    // precision for small angles.
    const Eigen::Quaterniond& q = error.so3().quaternion();
    const double angle = 2.0 * std::atan2(q.vec().norm(), std::abs(q.w()));
    RpePair pair{i, j, g0, g1, error.translation().norm(), angle};
    result.pairs.push_back(pair);
    trans.push_back(pair.trans_error_m);
    rot_deg.push_back(angle * 180.0 / std::numbers::pi);
  }

  if (result.pairs.size() < 2) {
    const double est_span = seconds_between(est.back().t, est.front().t);
    std::string why;
    if (est_span < options.delta_s) {
      why = "the estimate spans " + internal::number_text(est_span) +
            " s, less than the RPE delta of " + internal::number_text(options.delta_s) + " s";
    } else {
      why = std::to_string(result.pairs.size()) + " pose pairs " +
            internal::number_text(options.delta_s) + " s apart could be compared (need 2)";
      if (far_from_gt > 0) {
        why += "; " + std::to_string(far_from_gt) +
               " had no ground truth within 2 x the median ground-truth interval (" +
               internal::number_text(result.gt_max_time_difference_s) + " s)";
      }
      if (self_pairs > 0) {
        why += "; for " + std::to_string(self_pairs) +
               " poses the nearest pose to t + delta was the pose itself (delta shorter than "
               "half the estimate's sampling interval, or gaps in the estimate)";
      }
    }
    throw EvalError("RPE cannot be computed: " + why);
  }
  result.skipped_self_pairs = self_pairs;
  result.skipped_without_gt = far_from_gt;
  result.trans_m = error_stats(trans);
  result.rot_deg = error_stats(rot_deg);
  return result;
}

}  // namespace slam::eval
