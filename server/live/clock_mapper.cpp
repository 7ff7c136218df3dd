#include "server/live/clock_mapper.hpp"

#include <algorithm>

namespace server::live {

ClockMapper::ClockMapper(ClockMapperOptions options) : options_(options) {}

ClockMapper::Result ClockMapper::map(api::Time stamp, api::Time arrival) {
  const auto max_age_ns = static_cast<std::int64_t>(options_.max_stamp_age_s * 1e9);
  const auto max_lead_ns = static_cast<std::int64_t>(options_.max_stamp_lead_s * 1e9);
  const std::int64_t d = arrival.ns() - stamp.ns();  // offset this sample alone says
  std::lock_guard lock(mutex_);
  if (offset_ns_) {
    const std::int64_t lag = d - *offset_ns_;  // >= 0: arrived later than the fastest sample
    Reason why{};
    bool reject = false;
    if (lag < -max_lead_ns) {
      why = Reason::kStampFuture;
      reject = true;
    } else if (lag > max_age_ns) {
      why = Reason::kStampStale;
      reject = true;
    }
    if (reject) {
      if (++rejected_in_row_ < options_.relock_after) return {std::nullopt, why, 0.0};
      offset_ns_.reset();  // the source's clock jumped: take it anew below
      ++relocks_;
    }
  }
  rejected_in_row_ = 0;
  offset_ns_ = offset_ns_ ? std::min(d, *offset_ns_ + options_.creep_ns) : d;
  const std::int64_t t = stamp.ns() + *offset_ns_;
  return {api::Time::from_ns(t), Reason::kStampStale, static_cast<double>(arrival.ns() - t) * 1e-9};
}

double ClockMapper::offset_s() const {
  std::lock_guard lock(mutex_);
  return offset_ns_ ? static_cast<double>(*offset_ns_) * 1e-9 : 0.0;
}

std::uint64_t ClockMapper::relocks() const {
  std::lock_guard lock(mutex_);
  return relocks_;
}

}  // namespace server::live
