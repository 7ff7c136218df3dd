#pragma once
/// @file
/// server::live::StampGaps: images a stream lost before robotd saw them, counted from the gaps in
/// the stream's own stamps. A camera delivers at a fixed rate, so a spacing of k periods between
/// two consecutive images means k - 1 of them never arrived: replaced in the DDS reader's
/// keep-last history before robotd took them, lost on the network or in a full socket buffer (a
/// best-effort sample with a missing fragment is discarded whole), or skipped by the camera driver
/// itself; the stamps cannot tell these apart. The period: of the latest 15 spacings, those at
/// least half the median (not a burst of images written back to back), and within 0.75-1.5 times
/// the second smallest of these, are taken for single periods (however many of the others are
/// gaps, while fewer than about 2/3 are); their median, refined as the window's span over its whole
/// number of such periods. A depth image lost while its color arrived is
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
  /// images found missing. Counted as a deficit: the whole periods elapsed since an anchor stamp
  /// minus the images received since, taken when it has held for 3 images in a row, so that a
  /// late image followed by early ones (a publisher that stamps when it writes and catches up) is
  /// no loss; a loss is reported 2 images late.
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
  void reanchor(std::int64_t stamp_ns);
  static constexpr std::size_t kHold = 3;  // images a deficit must hold for
  std::int64_t anchor_ns_ = 0;
  std::int64_t since_anchor_ = 0;  // images after the anchor
  std::int64_t counted_ = 0;       // missing counted since the anchor
  std::array<std::int64_t, kHold> deficits_{};
  std::size_t deficits_n_ = 0;
};

}  // namespace server::live
