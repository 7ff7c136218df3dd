#pragma once
// Private to server_live: what the ros2 and v4l2 sources share on the way from a decoded sample to
// the sink: the per-stream stamp order, the clock mapping, the color/depth pairing and the health
// counters. Thread-safe (one mutex around order, mapping and pairing).

#include <array>
#include <cstdint>
#include <mutex>
#include <optional>

#include "server/live/clock_mapper.hpp"
#include "server/live/frame_pairer.hpp"
#include "server/live/health.hpp"
#include "server/live/source.hpp"
#include "server/live/stamp_gaps.hpp"

namespace server::live {

class InputCore {
 public:
  InputCore(double stream_timeout_s, ClockMapperOptions clock, FramePairerOptions pairing, const SampleSink& sink,
            Clock now);
  InputCore(const InputCore&) = delete;
  InputCore& operator=(const InputCore&) = delete;

  Health& health() { return health_; }
  api::Time now() const { return now_(); }

  /// Checks a received sample's stamp: after the stream's previous one (the source's stamp, so
  /// that the offset's creep never reorders a stream), then the clock mapping. nullopt: rejected,
  /// counted. For color and depth, the images missing before this one (a gap in the stamps) are
  /// counted kMissing.
  std::optional<ClockMapper::Result> admit(Stream s, api::Time stamp, api::Time arrival);
  /// A converted image at its admitted stamp: paired, and the frame it completes handed to the
  /// sink (its streams counted accepted with their latencies).
  void image(bool color, const ClockMapper::Result& admitted, api::Image image);

  /// The health with the clock mapping's figures.
  HealthSnapshot snapshot() const;

 private:
  const SampleSink& sink_;
  const Clock now_;
  Health health_;
  ClockMapper mapper_;
  std::mutex mutex_;  // below
  FramePairer pairer_;
  std::array<std::int64_t, kStreamCount> last_stamp_ns_;
  std::array<StampGaps, 2> gaps_;  // color, depth
  std::array<double, 2> latency_{};  // of the latest color / depth image
};

}  // namespace server::live
