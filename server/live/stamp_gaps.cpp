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
  // The single-period spacings: near the second smallest (the smallest may be an early image
  // after a late one); their median is the period, whatever share of the spacings are gaps.
  const std::int64_t anchor = s[1];
  std::array<std::int64_t, kWindow> single{};
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (s[i] * 4 >= anchor * 3 && s[i] * 2 <= anchor * 3) single[m++] = s[i];
  const double rough = static_cast<double>(single[m / 2]);  // sorted already; m >= 1 (the anchor)
  // Refined over every spacing, each divided by its whole number of periods: the gaps' spacings
  // carry the period too, with their jitter spread over several periods.
  std::array<double, kWindow> per{};
  for (std::size_t i = 0; i < n; ++i)
    per[i] = static_cast<double>(s[i]) / static_cast<double>(std::max<long long>(1, std::llround(static_cast<double>(s[i]) / rough)));
  std::nth_element(per.begin(), per.begin() + static_cast<std::ptrdiff_t>(n / 2), per.begin() + static_cast<std::ptrdiff_t>(n));
  return static_cast<std::int64_t>(std::llround(per[n / 2]));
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
    pending_ns_ = 0;
    return 0;
  }
  std::uint64_t missing = 0;
  const std::int64_t period = period_ns();
  const auto periods = [period](std::int64_t ns) {
    return std::llround(static_cast<double>(ns) / static_cast<double>(period));
  };
  if (pending_ns_ > 0) {
    // The previous spacing looked like a gap: decided over both spacings, so that a late image
    // followed by an early one (a publisher's jitter) is no loss: round(both / period) - 2.
    if (period > 0) missing = static_cast<std::uint64_t>(std::max(0LL, periods(pending_ns_ + spacing) - 2));
    pending_ns_ = 0;
  } else if (period > 0 && spacing * 2 > period * 3) {
    pending_ns_ = spacing;  // more than 1.5 periods: decided with the next image
  }
  spacings_[n_++ % kWindow] = spacing;
  return missing;
}

}  // namespace server::live
