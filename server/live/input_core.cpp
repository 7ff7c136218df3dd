#include "input_core.hpp"

namespace server::live {

InputCore::InputCore(double stream_timeout_s, ClockMapperOptions clock, FramePairerOptions pairing,
                     const SampleSink& sink, Clock now)
    : sink_(sink),
      now_(std::move(now)),
      health_(stream_timeout_s),
      mapper_(clock),
      pairer_(pairing, [this](bool color) { health_.count(color ? Stream::kColor : Stream::kDepth, Reason::kUnpaired); }),
      gaps_{StampGaps({stream_timeout_s, 8}), StampGaps({stream_timeout_s, 8})} {
  last_stamp_ns_.fill(INT64_MIN);
}

std::optional<ClockMapper::Result> InputCore::admit(Stream s, api::Time stamp, api::Time arrival) {
  std::lock_guard lock(mutex_);
  auto& last = last_stamp_ns_[static_cast<std::size_t>(s)];
  if (stamp.ns() <= last) {
    health_.count(s, Reason::kOutOfOrder);
    return std::nullopt;
  }
  // Every image in stamp order counts towards the gaps, also one rejected below (it arrived).
  if (s == Stream::kColor || s == Stream::kDepth)
    if (const std::uint64_t missing = gaps_[static_cast<std::size_t>(s)].add(stamp.ns()))
      health_.count(s, Reason::kMissing, missing);
  ClockMapper::Result m = mapper_.map(stamp, arrival);
  if (!m.t) {
    health_.count(s, m.reason);
    return std::nullopt;
  }
  last = stamp.ns();
  return m;
}

void InputCore::image(bool color, const ClockMapper::Result& admitted, api::Image img) {
  std::lock_guard lock(mutex_);
  latency_[color ? 0 : 1] = admitted.latency_s;
  std::optional<api::ImageFrame> f = color ? pairer_.add_color(*admitted.t, std::move(img))
                                           : pairer_.add_depth(*admitted.t, std::move(img));
  if (!f) return;
  health_.accepted(Stream::kColor, latency_[0]);
  if (!f->depth.empty()) health_.accepted(Stream::kDepth, latency_[1]);
  if (sink_.frame) sink_.frame(*f);  // under the lock: frames leave in stamp order
}

HealthSnapshot InputCore::snapshot() const {
  HealthSnapshot h = health_.snapshot(now_());
  h.clock_offset_s = mapper_.offset_s();
  h.clock_relocks = mapper_.relocks();
  return h;
}

}  // namespace server::live
