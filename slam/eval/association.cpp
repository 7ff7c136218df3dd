#include "slam/eval/association.hpp"

#include <algorithm>
#include <tuple>

#include "internal.hpp"
#include "slam/eval/error.hpp"

namespace slam::eval {
namespace {

void check_strictly_increasing(std::span<const api::Time> stamps, const char* which) {
  for (std::size_t i = 1; i < stamps.size(); ++i) {
    if (!(stamps[i - 1] < stamps[i])) {
      throw EvalError(std::string(which) + " stamps are not strictly increasing at index " +
                      std::to_string(i) + " (" + stamps[i - 1].to_string() + " then " +
                      stamps[i].to_string() + ")");
    }
  }
}

}  // namespace

std::vector<Association> associate(std::span<const api::Time> gt_stamps,
                                   std::span<const api::Time> est_stamps,
                                   const AssociationOptions& options) {
  const std::int64_t max_diff =
      internal::duration_ns("max difference", options.max_difference_s, true);
  const std::int64_t offset = internal::duration_ns("time offset", options.offset_s, false);
  check_strictly_increasing(gt_stamps, "ground-truth");
  check_strictly_increasing(est_stamps, "estimate");

  // Candidates (difference, a, b): the ground-truth stamps strictly inside the window around each
  // shifted estimate stamp. The shifted stamps increase, so the window's start only moves forward.
  struct Candidate {
    std::int64_t diff;
    std::size_t a;
    std::size_t b;
  };
  std::vector<Candidate> candidates;
  std::size_t lo = 0;
  for (std::size_t b = 0; b < est_stamps.size(); ++b) {
    const std::int64_t target = est_stamps[b].ns() + offset;
    while (lo < gt_stamps.size() && gt_stamps[lo].ns() <= target - max_diff) ++lo;
    for (std::size_t a = lo; a < gt_stamps.size() && gt_stamps[a].ns() < target + max_diff; ++a) {
      const std::int64_t d = gt_stamps[a].ns() - target;
      candidates.push_back({d < 0 ? -d : d, a, b});
    }
  }
  // associate.py sorts (diff, a, b) tuples; indices order as the stamps do.
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& x, const Candidate& y) {
    return std::tie(x.diff, x.a, x.b) < std::tie(y.diff, y.a, y.b);
  });

  std::vector<bool> gt_used(gt_stamps.size(), false);
  std::vector<bool> est_used(est_stamps.size(), false);
  std::vector<Association> matches;
  for (const Candidate& c : candidates) {
    if (gt_used[c.a] || est_used[c.b]) continue;
    gt_used[c.a] = true;
    est_used[c.b] = true;
    matches.push_back({c.a, c.b});
  }
  // Each gt stamp is used once, so sorting by a is sorting by (a, b).
  std::sort(matches.begin(), matches.end(),
            [](const Association& x, const Association& y) { return x.gt_index < y.gt_index; });
  return matches;
}

std::size_t closest_index(std::span<const api::Time> stamps, api::Time t) {
  if (stamps.empty()) throw EvalError("closest_index: no stamps");
  // evaluate_rpe.py's find_closest_index, line by line.
  auto distance = [&](std::size_t i) {
    const std::int64_t d = stamps[i].ns() - t.ns();
    return d < 0 ? -d : d;
  };
  std::size_t beginning = 0;
  std::int64_t difference = distance(0);
  std::size_t best = 0;
  std::size_t end = stamps.size();
  while (beginning < end) {
    const std::size_t middle = (end + beginning) / 2;
    if (distance(middle) < difference) {
      difference = distance(middle);
      best = middle;
    }
    if (t == stamps[middle]) return middle;
    if (stamps[middle] > t) {
      end = middle;
    } else {
      beginning = middle + 1;
    }
  }
  return best;
}

std::vector<api::Time> stamps_of(std::span<const api::StampedPose> poses) {
  std::vector<api::Time> out;
  out.reserve(poses.size());
  for (const auto& p : poses) out.push_back(p.t);
  return out;
}

}  // namespace slam::eval
