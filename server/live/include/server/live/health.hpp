#pragma once
/// @file
/// server::live health of live sensor input: per stream (color, depth, camera_info, imu, wheels)
/// the samples received and accepted, the rejected and dropped ones by reason, out-of-order
/// stamps, the rate, the latency (arrival on robotd's clock minus the stamp mapped onto it) and
/// whether the stream is up. Thread-safe: the sources' threads write, /metrics and the daemon read.

#include <array>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "api/time.hpp"

namespace server::live {

/// The streams of a live source.
enum class Stream : std::uint8_t { kColor, kDepth, kCameraInfo, kImu, kWheels };
inline constexpr std::size_t kStreamCount = 5;
const char* to_string(Stream stream);

/// Why a sample did not reach the engine. The first group rejects a sample as invalid, the
/// second drops a valid one.
enum class Reason : std::uint8_t {
  kEncoding,       ///< an image encoding this stream does not take (or big-endian data)
  kSize,           ///< width/height/step/data size inconsistent, or not the CameraInfo's / color's size
  kNoCameraInfo,   ///< an image before any CameraInfo on a source that has a camera_info topic
  kBadCameraInfo,  ///< CameraInfo with non-positive or non-finite intrinsics, or an unknown model
  kNonFinite,      ///< NaN/inf in an IMU or joint value, or a quantity marked not provided
  kMissingJoint,   ///< a JointState without the configured wheel joints' positions
  kStampFuture,    ///< stamp ahead of robotd's clock by more than max_stamp_lead_s
  kStampStale,     ///< stamp behind robotd's clock by more than max_stamp_age_s
  kOutOfOrder,     ///< stamp not after the stream's previous one
  // drops
  kUnpaired,       ///< no color/depth partner within the pairing tolerance
  kOverflow,       ///< lost or refused by DDS before robotd saw it (SAMPLE_LOST / SAMPLE_REJECTED)
  kMissing,        ///< an image that never arrived: a gap in the stream's stamps (StampGaps)
  kEngineBehind,   ///< handed over, then dropped before the tracker because it was behind
};
inline constexpr std::size_t kReasonCount = 13;
const char* to_string(Reason reason);
/// True for the reasons that drop a valid sample rather than reject an invalid one.
constexpr bool is_drop(Reason r) {
  return r == Reason::kUnpaired || r == Reason::kOverflow || r == Reason::kMissing || r == Reason::kEngineBehind;
}

/// One stream's figures at one moment.
struct StreamSnapshot {
  Stream stream = Stream::kColor;
  bool expected = false;      ///< the source subscribes to / opens this stream
  /// A sample arrived within the timeout; a stream not seen yet counts as up for the timeout
  /// after the source's first sample of any stream.
  bool up = false;
  std::uint64_t received = 0;
  std::uint64_t accepted = 0;  ///< handed on (frames: paired and handed to the engine)
  std::array<std::uint64_t, kReasonCount> by_reason{};
  std::uint64_t out_of_order() const { return by_reason[static_cast<std::size_t>(Reason::kOutOfOrder)]; }
  double rate_hz = 0.0;           ///< samples received over the last ~2 s
  double latency_p50_s = 0.0;     ///< over the latest 256 accepted samples
  double latency_p99_s = 0.0;
  double since_last_s = -1.0;     ///< seconds since the last sample; -1: none yet
};

/// The source's figures: every stream plus the clock mapping.
struct HealthSnapshot {
  std::array<StreamSnapshot, kStreamCount> streams;
  double clock_offset_s = 0.0;  ///< robotd time minus source time (0 until the first stamp)
  std::uint64_t clock_relocks = 0;  ///< the source clock jumped and the offset was taken anew
  /// Expected streams that are not up (after the first sample of any stream, so a source that
  /// has not started yet is "waiting", not "stopped").
  std::vector<Stream> stopped() const;
};

/// Prometheus text of a snapshot (families robotd_source_*; docs/config.md "Health").
std::string metrics_text(const HealthSnapshot& h, const std::string& source_type);

/// The counters behind a HealthSnapshot.
class Health {
 public:
  /// `timeout_s`: a stream with no sample for this long is down.
  explicit Health(double timeout_s);
  Health(const Health&) = delete;
  Health& operator=(const Health&) = delete;

  void expect(Stream s);
  void received(Stream s, api::Time arrival);
  /// Accepted with its latency (arrival minus the mapped stamp, s).
  void accepted(Stream s, double latency_s);
  void count(Stream s, Reason r, std::uint64_t n = 1);
  void set_clock(double offset_s, std::uint64_t relocks);

  /// Figures at `now` (robotd's clock).
  HealthSnapshot snapshot(api::Time now) const;

 private:
  struct Counters {
    bool expected = false;
    std::uint64_t received = 0, accepted = 0;
    std::array<std::uint64_t, kReasonCount> by_reason{};
    std::int64_t last_arrival_ns = INT64_MIN;
    std::vector<std::int64_t> arrivals;  // ring of the latest arrival stamps, for the rate
    std::size_t arrivals_next = 0;
    std::vector<double> latencies;  // ring of the latest latencies
    std::size_t latencies_next = 0;
  };
  const double timeout_s_;
  mutable std::mutex mutex_;
  std::array<Counters, kStreamCount> s_;
  bool any_sample_ = false;
  std::int64_t first_arrival_ns_ = 0;
  double clock_offset_s_ = 0.0;
  std::uint64_t clock_relocks_ = 0;
};

}  // namespace server::live
