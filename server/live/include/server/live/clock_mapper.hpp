#pragma once
/// @file
/// server::live::ClockMapper: a source's stamps (a camera driver's clock: Unix time for the
/// RealSense ROS 2 driver, anything for a replay) onto robotd's steady clock. The offset is the
/// smallest arrival-minus-stamp seen (the clock difference plus the fastest delivery), so that
/// every stream of the source shifts by the same amount and keeps its spacing exactly; it creeps
/// up by `creep_ns` a sample to follow a drifting clock. A stamp more than `max_lead` ahead of
/// that, or more than `max_age` behind, is rejected, until `relock_after` such stamps in a row say
/// the source's clock jumped (a restarted publisher): then the offset is taken anew.

#include <cstdint>
#include <mutex>
#include <optional>

#include "api/time.hpp"
#include "server/live/health.hpp"

namespace server::live {

struct ClockMapperOptions {
  double max_stamp_age_s = 1.0;   ///< older (after mapping) than this: kStampStale (default: 1 s)
  double max_stamp_lead_s = 0.5;  ///< ahead of the offset by more: kStampFuture (default: 0.5 s)
  std::int64_t creep_ns = 1000;   ///< upward drift allowed per sample (default: 1 us, 200 ppm at 200 Hz)
  int relock_after = 10;          ///< consecutive rejections that re-take the offset (default: 10)
};

class ClockMapper {
 public:
  explicit ClockMapper(ClockMapperOptions options = {});

  struct Result {
    std::optional<api::Time> t;   ///< the stamp on robotd's clock; nullopt: rejected
    Reason reason = Reason::kStampStale;  ///< when rejected
    double latency_s = 0.0;       ///< arrival minus the mapped stamp
  };
  /// Maps `stamp` (source clock) that arrived at `arrival` (robotd's clock). Thread-safe.
  Result map(api::Time stamp, api::Time arrival);

  double offset_s() const;
  std::uint64_t relocks() const;

 private:
  const ClockMapperOptions options_;
  mutable std::mutex mutex_;
  std::optional<std::int64_t> offset_ns_;
  int rejected_in_row_ = 0;
  std::uint64_t relocks_ = 0;
};

}  // namespace server::live
