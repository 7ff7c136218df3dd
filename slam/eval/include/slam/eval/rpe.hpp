#pragma once
/// @file
/// Relative pose error, as the TUM benchmark's evaluate_rpe.py --fixed_delta --delta_unit s
/// defines it: for estimate poses i and j about delta seconds apart, compare the estimated motion
/// between them with the ground-truth motion between the ground-truth poses nearest in time.

#include <cstddef>
#include <span>
#include <vector>

#include "api/samples.hpp"
#include "slam/eval/statistics.hpp"

namespace slam::eval {

/// Options of evaluate_rpe().
struct RpeOptions {
  /// Time between the two poses of a pair (s). Must be > 0. (default: 1, as evaluate_rpe.py)
  double delta_s = 1.0;
  /// Added to every estimate stamp before looking up ground truth (s). (default: 0)
  double offset_s = 0.0;
  /// Estimated relative translations are multiplied by this. Must be finite and > 0. (default: 1)
  double scale = 1.0;
};

/// One compared pose pair.
struct RpePair {
  std::size_t est_first = 0;   ///< estimate index i
  std::size_t est_second = 0;  ///< estimate index j, the pose nearest to t_i + delta
  std::size_t gt_first = 0;    ///< ground-truth index nearest to t_i + offset
  std::size_t gt_second = 0;   ///< ground-truth index nearest to t_j + offset
  double trans_error_m = 0.0;  ///< |translation of the error transform| (m)
  double rot_error_rad = 0.0;  ///< angle of the error transform's rotation (rad), in [0, pi]
};

/// Result of evaluate_rpe().
struct RpeResult {
  RpeOptions options;
  /// Pairs whose ground-truth stamps are further than this from the wanted time are skipped:
  /// twice the median interval between consecutive ground-truth stamps (s).
  double gt_max_time_difference_s = 0.0;
  std::vector<RpePair> pairs;  ///< in order of est_first
  /// Pairs not compared because the pose nearest t_i + delta was pose i itself (see
  /// docs/evaluation.md; the script would count them as zero error).
  std::size_t skipped_self_pairs = 0;
  /// Pairs not compared because a ground-truth stamp was further than gt_max_time_difference_s.
  std::size_t skipped_without_gt = 0;
  ErrorStats trans_m;  ///< translational error statistics (m)
  ErrorStats rot_deg;  ///< rotational error statistics (deg)
};

/// RPE of `est` against `gt`, both sorted by stamp with unique stamps. Uses every pair (the
/// script samples 10000 at random beyond that) and skips pairs with i == j (see
/// docs/evaluation.md). Throws EvalError, with the reason, when fewer than 2 pairs can be
/// compared (for instance when the estimate spans less than delta), on unsorted stamps or on
/// invalid options.
RpeResult evaluate_rpe(std::span<const api::StampedPose> gt, std::span<const api::StampedPose> est,
                       const RpeOptions& options = {});

}  // namespace slam::eval
