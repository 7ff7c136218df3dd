#pragma once
/// @file
/// server::live::StampGaps: images a stream lost before robotd saw them, counted from the gaps in
/// the stream's own stamps. A camera delivers at a fixed rate, so a spacing of k periods between
/// two consecutive images means k - 1 of them never arrived: replaced in the DDS reader's
/// keep-last history before robotd took them, lost on the network or in a full socket buffer (a
/// best-effort sample with a missing fragment is discarded whole), or skipped by the camera driver
/// itself; the stamps cannot tell these apart. The period: the spacings within 0.75-1.5 times the
/// second smallest of the latest 15 are taken for single periods (however many of the others are
/// gaps, unless nearly all are); their median, refined as the median of every spacing divided by
/// its whole number of such periods. A depth image lost while its color arrived is
/// also the color's `unpaired`. A pause longer than `max_gap_s` is the stream stopping and starting
/// again (reported as down meanwhile), not lost images: the period is learnt anew after it.

#include <array>
#include <cstddef>
#include <cstdint>

namespace server::live {

struct StampGapsOptions {
  double max_gap_s = 0.5;         ///< longer pauses are not counted (the stream timeout; default 0.5 s)
  std::size_t min_spacings = 8;   ///< spacings seen before gaps are counted (default: 8)
};

class StampGaps {
 public:
  explicit StampGaps(StampGapsOptions options = {});
  /// The next stamp of the stream (source clock, ns, after the previous one): the number of
  /// images found missing. A spacing of more than 1.5 periods is decided at the next image, over
  /// both spacings (round(sum / period) - 2), so that a late image followed by an early one, a
  /// publisher's jitter, is no loss; a loss is reported one image late.
  std::uint64_t add(std::int64_t stamp_ns);
  /// The stream's period (ns) as estimated so far; 0 before `min_spacings` spacings.
  std::int64_t period_ns() const;

 private:
  static constexpr std::size_t kWindow = 15;
  const StampGapsOptions options_;
  std::int64_t last_ns_ = 0;
  bool any_ = false;
  std::array<std::int64_t, kWindow> spacings_{};
  std::size_t n_ = 0;  // spacings recorded (the window holds the latest kWindow)
  std::int64_t pending_ns_ = 0;  // a spacing of more than 1.5 periods, decided at the next image
};

}  // namespace server::live
