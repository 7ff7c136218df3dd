#include "server/live/stamp_gaps.hpp"

#include <algorithm>
#include <cmath>

namespace server::live {

StampGaps::StampGaps(StampGapsOptions options) : options_(options) {}

std::int64_t StampGaps::period_ns() const {
  if (n_ < options_.min_spacings) return 0;
  const std::size_t n = std::min(n_, kWindow);
  std::array<std::int64_t, kWindow> s = spacings_;
  std::sort(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(n));
  // The single-period spacings: near the second smallest of those at least half the median (the
  // smallest may be an early image after a late one; a burst written back to back is tinier).
  const std::int64_t median = s[n / 2];
  std::size_t first = 0;
  while (first + 2 < n && s[first] * 2 < median) ++first;
  const std::int64_t anchor = s[first + 1];
  std::array<std::int64_t, kWindow> single{};
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (s[i] * 4 >= anchor * 3 && s[i] * 2 <= anchor * 3) single[m++] = s[i];
  const double rough = static_cast<double>(single[m / 2]);  // sorted already; m >= 1 (the anchor)
  // Refined over every spacing: their sum over their whole numbers of such periods (the sum is the
  // window's span, so each image's jitter cancels but at the two ends; a burst's spacings count 0).
  std::int64_t span = 0, periods = 0;
  for (std::size_t i = 0; i < n; ++i) {
    span += s[i];
    periods += std::llround(static_cast<double>(s[i]) / rough);
  }
  return periods > 0 ? span / periods : static_cast<std::int64_t>(rough);
}

void StampGaps::reanchor(std::int64_t stamp_ns) {
  anchor_ns_ = stamp_ns;
  since_anchor_ = 0;
  counted_ = 0;
  deficits_n_ = 0;
}

std::uint64_t StampGaps::add(std::int64_t stamp_ns) {
  if (!any_) {
    any_ = true;
    last_ns_ = stamp_ns;
    reanchor(stamp_ns);
    return 0;
  }
  const std::int64_t spacing = stamp_ns - last_ns_;
  last_ns_ = stamp_ns;
  if (spacing <= 0) return 0;
  if (static_cast<double>(spacing) * 1e-9 > options_.max_gap_s) {
    n_ = 0;  // stopped and started again, perhaps at another rate: learn the period anew
    reanchor(stamp_ns);
    return 0;
  }
  spacings_[n_++ % kWindow] = spacing;
  const std::int64_t period = period_ns();
  if (period <= 0) {
    reanchor(stamp_ns);  // still learning the period
    return 0;
  }
  ++since_anchor_;
  const std::int64_t elapsed = std::llround(static_cast<double>(stamp_ns - anchor_ns_) / static_cast<double>(period));
  deficits_[deficits_n_++ % kHold] = elapsed - since_anchor_;  // < 0: images early (a burst)
  if (deficits_n_ < kHold) return 0;
  const std::int64_t held = *std::min_element(deficits_.begin(), deficits_.end());
  std::uint64_t missing = 0;
  if (held > counted_) {
    missing = static_cast<std::uint64_t>(held - counted_);
    counted_ = held;
  }
  // A fresh anchor now and then, at an image that owes nothing beyond what is counted (a larger
  // deficit before it was a late image, since made up), so that the period's error does not add up.
  if (since_anchor_ >= 8 && elapsed - since_anchor_ == counted_) reanchor(stamp_ns);
  return missing;
}

}  // namespace server::live
