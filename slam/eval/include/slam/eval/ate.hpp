#pragma once
/// @file
/// Absolute trajectory error, as the TUM benchmark's evaluate_ate.py defines it: associate the
/// stamps, scale the estimate's positions, align them onto the ground truth (Horn: rotation and
/// translation), and take the distance of each aligned estimate position to its ground truth.

#include <Eigen/Core>
#include <cstddef>
#include <span>
#include <string_view>
#include <vector>

#include "api/samples.hpp"
#include "slam/eval/association.hpp"
#include "slam/eval/statistics.hpp"
#include "slam/geometry/se3.hpp"

namespace slam::eval {

/// The transform fitted before the errors are measured.
enum class AlignmentKind {
  kSE3,   ///< rotation + translation (Horn), as evaluate_ate.py. The default.
  kSim3,  ///< rotation + translation + scale (Umeyama): for monocular estimates of unknown scale
  kNone,  ///< no alignment: the estimate is taken in the ground-truth frame as it is
};

/// "se3", "sim3" or "none".
std::string_view to_string(AlignmentKind kind);

/// Options of evaluate_ate().
struct AteOptions {
  /// Association window (s): pairs need |t_gt - (t_est + offset_s)| < this. (default: 0.02)
  double max_difference_s = 0.02;
  /// Added to every estimate stamp before association (s). (default: 0)
  double offset_s = 0.0;
  /// Estimate positions are multiplied by this before alignment (evaluate_ate.py --scale).
  /// Must be finite and > 0. (default: 1)
  double scale = 1.0;
  /// (default: kSE3, as evaluate_ate.py)
  AlignmentKind align = AlignmentKind::kSE3;
};

/// One associated pose pair and its error.
struct AtePair {
  std::size_t gt_index = 0;   ///< into the ground-truth trajectory
  std::size_t est_index = 0;  ///< into the estimated trajectory
  double error_m = 0.0;       ///< |T_gt_est * (scale * p_est) - p_gt| (m)
};

/// Result of evaluate_ate().
struct AteResult {
  AteOptions options;
  /// Maps the scaled estimate's world frame onto the ground truth's:
  /// p_gt ~= T_gt_est * (options.scale * p_est). Its scale is 1 unless options.align is kSim3.
  geometry::Sim3 T_gt_est;
  std::vector<AtePair> pairs;  ///< sorted by ground-truth stamp
  ErrorStats error_m;          ///< statistics of the pairs' error_m (m)
};

/// ATE of `est` against `gt` (both sorted by stamp with unique stamps, as
/// slam::io::read_tum_trajectory returns them). Throws EvalError when fewer than 3 pose pairs
/// associate (the message gives both time ranges), when the associated estimate positions all
/// coincide, or on invalid options.
AteResult evaluate_ate(std::span<const api::StampedPose> gt, std::span<const api::StampedPose> est,
                       const AteOptions& options = {});

/// An estimate position as the ATE saw it: scaled, then aligned into the ground-truth frame (m).
Eigen::Vector3d aligned_position(const AteResult& ate, const Eigen::Vector3d& p_est);

}  // namespace slam::eval
