#include "slam/eval/ate.hpp"

#include <stdexcept>

#include "internal.hpp"
#include "slam/eval/error.hpp"
#include "slam/geometry/alignment.hpp"

namespace slam::eval {
namespace {

std::string time_range(std::span<const api::StampedPose> poses, std::int64_t offset_ns) {
  if (poses.empty()) return "no poses";
  return "[" + internal::seconds_text(poses.front().t.ns() + offset_ns) + ", " +
         internal::seconds_text(poses.back().t.ns() + offset_ns) + "] s";
}

}  // namespace

std::string_view to_string(AlignmentKind kind) {
  switch (kind) {
    case AlignmentKind::kSE3:
      return "se3";
    case AlignmentKind::kSim3:
      return "sim3";
    case AlignmentKind::kNone:
      return "none";
  }
  return "?";
}

AteResult evaluate_ate(std::span<const api::StampedPose> gt, std::span<const api::StampedPose> est,
                       const AteOptions& options) {
  internal::check_scale(options.scale);
  const std::int64_t offset_ns = internal::duration_ns("time offset", options.offset_s, false);
  const std::vector<api::Time> gt_stamps = stamps_of(gt);
  const std::vector<api::Time> est_stamps = stamps_of(est);
  const std::vector<Association> matches =
      associate(gt_stamps, est_stamps, {options.max_difference_s, options.offset_s});
  if (matches.size() < 3) {
    throw EvalError("only " + std::to_string(matches.size()) +
                    " pose pairs associate (ATE needs at least 3): ground truth spans " +
                    time_range(gt, 0) + ", estimate " + time_range(est, offset_ns) +
                    (offset_ns != 0 ? " after the time offset" : "") + ", max difference " +
                    internal::number_text(options.max_difference_s) +
                    " s; are these the right files, or is a " + "time offset (--offset) needed?");
  }

  const auto n = static_cast<Eigen::Index>(matches.size());
  Eigen::Matrix3Xd model(3, n);  // estimate, scaled
  Eigen::Matrix3Xd data(3, n);   // ground truth
  for (Eigen::Index k = 0; k < n; ++k) {
    const Association& m = matches[static_cast<std::size_t>(k)];
    model.col(k) = options.scale * est[m.est_index].p;
    data.col(k) = gt[m.gt_index].p;
  }

  AteResult result;
  result.options = options;
  if (options.align != AlignmentKind::kNone) {
    try {
      result.T_gt_est = geometry::align_points(model, data,
                                               options.align == AlignmentKind::kSim3
                                                   ? geometry::AlignmentKind::kSim3
                                                   : geometry::AlignmentKind::kSE3);
    } catch (const std::invalid_argument& e) {
      throw EvalError(std::string("cannot align the estimate onto the ground truth (") + e.what() +
                      "): the " + std::to_string(n) +
                      " associated estimate positions do not span any extent");
    }
  }

  std::vector<double> errors;
  errors.reserve(matches.size());
  result.pairs.reserve(matches.size());
  for (Eigen::Index k = 0; k < n; ++k) {
    const Association& m = matches[static_cast<std::size_t>(k)];
    const double e = (result.T_gt_est * Eigen::Vector3d(model.col(k)) - data.col(k)).norm();
    errors.push_back(e);
    result.pairs.push_back({m.gt_index, m.est_index, e});
  }
  result.error_m = error_stats(errors);
  return result;
}

Eigen::Vector3d aligned_position(const AteResult& ate, const Eigen::Vector3d& p_est) {
  return ate.T_gt_est * (ate.options.scale * p_est);
}

}  // namespace slam::eval
