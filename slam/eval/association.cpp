#include "slam/eval/association.hpp"

#include "internal.hpp"
#include "slam/eval/error.hpp"
#include "slam/io/tum.hpp"

namespace slam::eval {
std::vector<Association> associate(std::span<const api::Time> gt_stamps,
                                   std::span<const api::Time> est_stamps,
                                   const AssociationOptions& options) {
  internal::duration_ns("max difference", options.max_difference_s, true);  // validates
  const std::int64_t offset = internal::duration_ns("time offset", options.offset_s, false);
  internal::check_strictly_increasing(gt_stamps, "ground-truth");
  internal::check_strictly_increasing(est_stamps, "estimate");

  // associate.py compares a with b + offset: shifting the estimate stamps by the offset keeps
  // both the differences and the (difference, a, b) order, so slam::io's offset-free associate()
  // gives the script's matches.
  std::vector<api::Time> shifted;
  shifted.reserve(est_stamps.size());
  for (const api::Time& t : est_stamps) shifted.push_back(api::Time::from_ns(t.ns() + offset));
  const std::vector<api::Time> gt(gt_stamps.begin(), gt_stamps.end());
  std::vector<Association> matches;
  for (const auto& [a, b] : io::associate(gt, shifted, options.max_difference_s)) {
    matches.push_back({a, b});
  }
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
