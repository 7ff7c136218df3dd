#include "server/live/health.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace server::live {

namespace {
constexpr std::size_t kRing = 256;
}

const char* to_string(Stream s) {
  switch (s) {
    case Stream::kColor: return "color";
    case Stream::kDepth: return "depth";
    case Stream::kCameraInfo: return "camera_info";
    case Stream::kImu: return "imu";
    case Stream::kWheels: return "wheels";
  }
  return "?";
}

const char* to_string(Reason r) {
  switch (r) {
    case Reason::kEncoding: return "encoding";
    case Reason::kSize: return "size";
    case Reason::kNoCameraInfo: return "no_camera_info";
    case Reason::kBadCameraInfo: return "bad_camera_info";
    case Reason::kNonFinite: return "non_finite";
    case Reason::kMissingJoint: return "missing_joint";
    case Reason::kStampFuture: return "stamp_future";
    case Reason::kStampStale: return "stamp_stale";
    case Reason::kOutOfOrder: return "out_of_order";
    case Reason::kUnpaired: return "unpaired";
    case Reason::kOverflow: return "overflow";
    case Reason::kMissing: return "missing";
    case Reason::kEngineBehind: return "engine_behind";
  }
  return "?";
}

std::vector<Stream> HealthSnapshot::stopped() const {
  std::vector<Stream> out;
  bool any = false;
  for (const auto& s : streams) any = any || s.received > 0;
  if (!any) return out;
  for (const auto& s : streams)
    if (s.expected && !s.up) out.push_back(s.stream);
  return out;  // (a never-seen stream is up for the timeout after the first sample of any)
}

Health::Health(double timeout_s) : timeout_s_(timeout_s) {
  for (auto& c : s_) {
    c.arrivals.assign(kRing, INT64_MIN);
    c.latencies.reserve(kRing);
  }
}

void Health::expect(Stream s) {
  std::lock_guard lock(mutex_);
  s_[static_cast<std::size_t>(s)].expected = true;
}

void Health::received(Stream s, api::Time arrival) {
  std::lock_guard lock(mutex_);
  Counters& c = s_[static_cast<std::size_t>(s)];
  ++c.received;
  c.last_arrival_ns = arrival.ns();
  c.arrivals[c.arrivals_next++ % kRing] = arrival.ns();
  if (!any_sample_) first_arrival_ns_ = arrival.ns();
  any_sample_ = true;
}

void Health::accepted(Stream s, double latency_s) {
  std::lock_guard lock(mutex_);
  Counters& c = s_[static_cast<std::size_t>(s)];
  ++c.accepted;
  if (c.latencies.size() < kRing) c.latencies.push_back(latency_s);
  else c.latencies[c.latencies_next++ % kRing] = latency_s;
}

void Health::count(Stream s, Reason r, std::uint64_t n) {
  std::lock_guard lock(mutex_);
  s_[static_cast<std::size_t>(s)].by_reason[static_cast<std::size_t>(r)] += n;
}

void Health::set_clock(double offset_s, std::uint64_t relocks) {
  std::lock_guard lock(mutex_);
  clock_offset_s_ = offset_s;
  clock_relocks_ = relocks;
}

HealthSnapshot Health::snapshot(api::Time now) const {
  HealthSnapshot h;
  std::lock_guard lock(mutex_);
  h.clock_offset_s = clock_offset_s_;
  h.clock_relocks = clock_relocks_;
  for (std::size_t i = 0; i < kStreamCount; ++i) {
    const Counters& c = s_[i];
    StreamSnapshot& o = h.streams[i];
    o.stream = static_cast<Stream>(i);
    o.expected = c.expected;
    o.received = c.received;
    o.accepted = c.accepted;
    o.by_reason = c.by_reason;
    if (c.last_arrival_ns != INT64_MIN) {
      o.since_last_s = static_cast<double>(now.ns() - c.last_arrival_ns) * 1e-9;
      o.up = o.since_last_s <= timeout_s_;
    } else {
      // Never seen: given the timeout from the source's first sample of any stream (streams of
      // one driver start a little apart), then down.
      o.up = any_sample_ && static_cast<double>(now.ns() - first_arrival_ns_) * 1e-9 <= timeout_s_;
    }
    // Rate: arrivals within the last 2 s.
    constexpr std::int64_t kWindowNs = 2'000'000'000;
    std::size_t n = 0;
    for (std::int64_t a : c.arrivals)
      if (a != INT64_MIN && now.ns() - a <= kWindowNs) ++n;
    o.rate_hz = static_cast<double>(n) / 2.0;
    if (!c.latencies.empty()) {
      std::vector<double> l = c.latencies;
      std::sort(l.begin(), l.end());
      const auto q = [&](double p) {
        const auto rank = static_cast<std::size_t>(std::ceil(p * static_cast<double>(l.size())));
        return l[std::clamp<std::size_t>(rank, 1, l.size()) - 1];
      };
      o.latency_p50_s = q(0.5);
      o.latency_p99_s = q(0.99);
    }
  }
  return h;
}

std::string metrics_text(const HealthSnapshot& h, const std::string& type) {
  std::ostringstream o;
  const auto family = [&o](const char* name, const char* kind, const char* help) {
    o << "# HELP robotd_source_" << name << " " << help << "\n# TYPE robotd_source_" << name << " " << kind << "\n";
  };
  const auto label = [&type](const StreamSnapshot& s) {
    return std::string("{source=\"") + type + "\",stream=\"" + to_string(s.stream) + "\"";
  };
  family("up", "gauge", "1 when the stream delivered a sample within the timeout (expected streams only).");
  for (const auto& s : h.streams)
    if (s.expected) o << "robotd_source_up" << label(s) << "} " << (s.up ? 1 : 0) << "\n";
  family("received_total", "counter", "Samples received, by stream.");
  for (const auto& s : h.streams)
    if (s.expected) o << "robotd_source_received_total" << label(s) << "} " << s.received << "\n";
  family("accepted_total", "counter", "Samples handed to the engine (images: as part of a frame).");
  for (const auto& s : h.streams)
    if (s.expected) o << "robotd_source_accepted_total" << label(s) << "} " << s.accepted << "\n";
  family("rejected_total", "counter", "Invalid samples rejected, by stream and reason.");
  for (const auto& s : h.streams)
    for (std::size_t r = 0; r < kReasonCount; ++r)
      if (s.expected && !is_drop(static_cast<Reason>(r)))
        o << "robotd_source_rejected_total" << label(s) << ",reason=\"" << to_string(static_cast<Reason>(r))
          << "\"} " << s.by_reason[r] << "\n";
  family("dropped_total", "counter", "Valid samples dropped, by stream and reason.");
  for (const auto& s : h.streams)
    for (std::size_t r = 0; r < kReasonCount; ++r)
      if (s.expected && is_drop(static_cast<Reason>(r)))
        o << "robotd_source_dropped_total" << label(s) << ",reason=\"" << to_string(static_cast<Reason>(r))
          << "\"} " << s.by_reason[r] << "\n";
  family("out_of_order_total", "counter", "Samples whose stamp was not after the stream's previous one (rejected).");
  for (const auto& s : h.streams)
    if (s.expected) o << "robotd_source_out_of_order_total" << label(s) << "} " << s.out_of_order() << "\n";
  family("rate_hz", "gauge", "Samples received per second over the last 2 s.");
  for (const auto& s : h.streams)
    if (s.expected) o << "robotd_source_rate_hz" << label(s) << "} " << s.rate_hz << "\n";
  family("latency_seconds", "summary", "Arrival minus the stamp on robotd's clock (latest 256 accepted samples).");
  for (const auto& s : h.streams) {
    if (!s.expected) continue;
    o << "robotd_source_latency_seconds" << label(s) << ",quantile=\"0.5\"} " << s.latency_p50_s << "\n";
    o << "robotd_source_latency_seconds" << label(s) << ",quantile=\"0.99\"} " << s.latency_p99_s << "\n";
  }
  family("clock_offset_seconds", "gauge", "robotd's clock minus the source's stamps.");
  o.precision(17);  // Unix-to-steady offsets are ~1e9 s: keep the microseconds
  o << "robotd_source_clock_offset_seconds{source=\"" << type << "\"} " << h.clock_offset_s << "\n";
  o.precision(6);
  family("clock_relocks_total", "counter", "Times the source's clock jumped and the offset was taken anew.");
  o << "robotd_source_clock_relocks_total{source=\"" << type << "\"} " << h.clock_relocks << "\n";
  return o.str();
}

}  // namespace server::live
