#pragma once
/// @file
/// Matching the stamps of two trajectories, exactly as the TUM benchmark's associate.py does,
/// and the nearest-stamp search of its evaluate_rpe.py. All arithmetic is on integer
/// nanoseconds (api::Time), so borderline differences are decided exactly.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "api/samples.hpp"
#include "api/time.hpp"

namespace slam::eval {

/// How associate() pairs stamps.
struct AssociationOptions {
  /// A candidate pair needs |t_gt - (t_est + offset_s)| < max_difference_s (strict), in seconds.
  /// (default: 0.02, as associate.py; must be > 0 and at most 1e6)
  double max_difference_s = 0.02;
  /// Time offset added to every estimate stamp before comparing (s). (default: 0; |.| <= 1e6)
  double offset_s = 0.0;
};

/// One associated pair: indices into the ground-truth and estimate stamp lists.
struct Association {
  std::size_t gt_index = 0;
  std::size_t est_index = 0;

  friend bool operator==(const Association&, const Association&) = default;
};

/// associate.py: every candidate pair (a, b) with |a - (b + offset)| < max_difference, taken
/// greedily in order of increasing difference (ties by a, then b) so that each stamp is used at
/// most once; the result is sorted by ground-truth stamp. Both lists must be strictly increasing
/// (as slam::io::read_tum_trajectory returns them). Runs in O((n + k) log(m + k)) for k
/// candidates (slam::io::associate's windowed search, not the script's O(n m) scan), with
/// identical results.
/// Throws EvalError on invalid options or unsorted stamps.
std::vector<Association> associate(std::span<const api::Time> gt_stamps,
                                   std::span<const api::Time> est_stamps,
                                   const AssociationOptions& options = {});

/// evaluate_rpe.py's find_closest_index(L, t): the index of the element of `stamps` nearest to
/// `t`, found by the script's own bisection, so that ties resolve the same way (the first element
/// visited at the smallest distance wins). `stamps` must be sorted and non-empty.
std::size_t closest_index(std::span<const api::Time> stamps, api::Time t);

/// The stamps of a trajectory, in order.
std::vector<api::Time> stamps_of(std::span<const api::StampedPose> poses);

}  // namespace slam::eval
