#include "server/live/stamp_gaps.hpp"

#include <algorithm>
#include <cmath>

namespace server::live {

StampGaps::StampGaps(StampGapsOptions options) : options_(options) {}

std::int64_t StampGaps::period_ns() const {
  if (n_ < options_.min_spacings) return 0;
  const std::size_t n = std::min(n_, kWindow);
  std::array<std::int64_t, kWindow> s = spacings_;
  const std::size_t k = n / 4;  // the 25th percentile: robust to jitter, and to gaps while they are fewer than 3/4
  std::nth_element(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(k), s.begin() + static_cast<std::ptrdiff_t>(n));
  return s[k];
}

std::uint64_t StampGaps::add(std::int64_t stamp_ns) {
  if (!any_) {
    any_ = true;
    last_ns_ = stamp_ns;
    return 0;
  }
  const std::int64_t spacing = stamp_ns - last_ns_;
  last_ns_ = stamp_ns;
  if (spacing <= 0) return 0;
  if (static_cast<double>(spacing) * 1e-9 > options_.max_gap_s) {
    n_ = 0;  // stopped and started again, perhaps at another rate: learn the period anew
    return 0;
  }
  std::uint64_t missing = 0;
  const std::int64_t period = period_ns();
  // More than 1.5 periods: round(spacing / period) - 1 images between the two.
  if (period > 0 && spacing * 2 > period * 3)
    missing = static_cast<std::uint64_t>(std::llround(static_cast<double>(spacing) / static_cast<double>(period))) - 1;
  spacings_[n_++ % kWindow] = spacing;
  return missing;
}

}  // namespace server::live
