#include "drive/canopen_master.hpp"

#include <algorithm>
#include <cstdio>
#include <deque>
#include <stdexcept>

namespace drive::canopen {

using namespace protocol;

struct Master::Node {
  std::uint8_t id = 0;
  NodeStatus status;          // guarded by Master::mutex_
  std::mutex sdo_transfer;    // one SDO transfer at a time per node
  bool sdo_waiting = false;   // guarded by Master::mutex_
  std::deque<can_frame> sdo_answers;  // guarded by Master::mutex_
};

namespace {
std::string hex(std::uint32_t v, int width) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%0*X", width, v);
  return b;
}
can_frame sdo_frame(std::uint8_t node, std::uint8_t cs, std::uint16_t index, std::uint8_t sub, std::uint32_t data) {
  can_frame f{};
  f.can_id = kSdoRxBase + node;
  f.can_dlc = 8;
  f.data[0] = cs;
  put_le(f.data + 1, index, 2);
  f.data[3] = sub;
  put_le(f.data + 4, data, 4);
  return f;
}
}  // namespace

Master::Master(CanBus& bus, MasterConfig config) : bus_(bus), config_(std::move(config)) {
  if (!config_.clock) config_.clock = steady_now;
  for (std::uint8_t id : config_.node_ids) {
    if (id < 1 || id > 127) throw std::invalid_argument("CANopen node id must be 1-127, got " + std::to_string(id));
    auto n = std::make_unique<Node>();
    n->id = id;
    n->status.id = id;
    nodes_[id] = std::move(n);
  }
}

Master::~Master() { stop(); }

void Master::set_handlers(NodeEventHandler on_node, EmcyHandler on_emcy, FrameHandler on_frame,
                          BusEventHandler on_bus) {
  on_node_ = std::move(on_node);
  on_emcy_ = std::move(on_emcy);
  on_other_ = std::move(on_frame);
  on_bus_ = std::move(on_bus);
}

std::error_code Master::start() {
  bus_.set_handlers([this](const can_frame& f, api::Time t) { on_frame(f, t); },
                    [this](const BusEvent& e) { on_bus_event(e); });
  return bus_.start();
}

void Master::stop() {
  stop_sync();
  bus_.stop();
}

Master::Node* Master::find(std::uint8_t id) const {
  auto it = nodes_.find(id);
  return it == nodes_.end() ? nullptr : it->second.get();
}

void Master::on_bus_event(const BusEvent& event) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++counters_.bus_events;
  }
  if (on_bus_) on_bus_(event);
}

void Master::on_frame(const can_frame& frame, api::Time) {
  const api::Time now = config_.clock();
  if (frame.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++counters_.unknown_frames;
    return;
  }
  const std::uint32_t id = frame.can_id & CAN_SFF_MASK;
  const std::uint32_t function = id & 0x780;
  const auto node_id = static_cast<std::uint8_t>(id & 0x7F);
  Node* node = node_id ? find(node_id) : nullptr;

  if (node && function == kHeartbeatBase) {
    if (frame.can_dlc < 1) {
      std::lock_guard<std::mutex> lock(mutex_);
      ++counters_.malformed;
      return;
    }
    const auto state = static_cast<NmtState>(frame.data[0] & 0x7F);
    std::vector<NodeEvent> events;
    NodeStatus snapshot;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      NodeStatus& s = node->status;
      if (s.lost) events.push_back(NodeEvent::kRecovered);
      s.lost = false;
      s.seen = true;
      s.last_heartbeat = now;
      ++s.heartbeats;
      if (state == NmtState::kBootUp) {
        ++s.boot_ups;
        s.nmt = NmtState::kPreOperational;  // a node enters pre-operational after its boot-up
        events.push_back(NodeEvent::kBootUp);
      } else if (state != s.nmt) {
        s.nmt = state;
        events.push_back(NodeEvent::kStateChanged);
      }
      snapshot = s;
    }
    changed_.notify_all();
    if (on_node_) {
      for (NodeEvent e : events) on_node_(node_id, e, snapshot);
    }
    return;
  }
  if (node && function == kSdoTxBase) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (frame.can_dlc < 8) {
        ++counters_.malformed;
        return;
      }
      if (!node->sdo_waiting) {
        ++counters_.unexpected_sdo;
        return;
      }
      node->sdo_answers.push_back(frame);
    }
    changed_.notify_all();
    return;
  }
  if (node && function == kEmcyBase) {
    if (frame.can_dlc < 3) {
      std::lock_guard<std::mutex> lock(mutex_);
      ++counters_.malformed;
      return;
    }
    if (on_emcy_) on_emcy_(node_id, static_cast<std::uint16_t>(get_le(frame.data, 2)), frame.data[2], now);
    return;
  }
  if (on_other_ && on_other_(frame, now)) return;
  std::lock_guard<std::mutex> lock(mutex_);
  ++counters_.unknown_frames;
}

std::error_code Master::nmt(NmtCommand command, std::uint8_t node) {
  return bus_.send(make_frame(kNmt, {static_cast<std::uint8_t>(command), node}));
}

bool Master::wait_boot_up(std::uint8_t id, std::uint64_t boot_ups_before, std::chrono::milliseconds timeout) {
  Node* node = find(id);
  if (!node) return false;
  std::unique_lock<std::mutex> lock(mutex_);
  return changed_.wait_for(lock, timeout, [&] { return node->status.boot_ups > boot_ups_before; });
}

bool Master::wait_seen(std::uint8_t id, std::chrono::milliseconds timeout) {
  Node* node = find(id);
  if (!node) return false;
  std::unique_lock<std::mutex> lock(mutex_);
  return changed_.wait_for(lock, timeout, [&] { return node->status.seen; });
}

NodeStatus Master::node_status(std::uint8_t id) const {
  Node* node = find(id);
  if (!node) return {};
  std::lock_guard<std::mutex> lock(mutex_);
  return node->status;
}

std::vector<std::uint8_t> Master::check_heartbeats(api::Time now) {
  std::vector<std::pair<std::uint8_t, NodeStatus>> lost;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto limit_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(config_.heartbeat_consumer_time).count();
    for (auto& [id, node] : nodes_) {
      NodeStatus& s = node->status;
      if (!s.seen || s.lost || config_.heartbeat_consumer_time.count() == 0) continue;
      if (now.ns() - s.last_heartbeat.ns() > limit_ns) {
        s.lost = true;
        lost.emplace_back(id, s);
      }
    }
  }
  std::vector<std::uint8_t> ids;
  for (auto& [id, status] : lost) {
    ids.push_back(id);
    if (on_node_) on_node_(id, NodeEvent::kLost, status);
  }
  return ids;
}

void Master::expect_heartbeat(std::uint8_t id) {
  Node* node = find(id);
  if (!node) return;
  const api::Time now = config_.clock();
  std::lock_guard<std::mutex> lock(mutex_);
  node->status.seen = true;
  node->status.last_heartbeat = now;
}

// ---- SDO client ----

bool Master::exchange(Node& node, const can_frame& request, can_frame& answer, std::error_code& ec) {
  std::unique_lock<std::mutex> lock(mutex_);
  node.sdo_answers.clear();
  node.sdo_waiting = true;
  lock.unlock();
  ec = bus_.send(request);
  lock.lock();
  if (ec) {
    node.sdo_waiting = false;
    return false;
  }
  const bool got = changed_.wait_for(lock, config_.sdo_timeout, [&] { return !node.sdo_answers.empty(); });
  node.sdo_waiting = false;
  if (!got) return false;
  answer = node.sdo_answers.front();
  node.sdo_answers.clear();
  return true;
}

SdoResult Master::sdo_fail(Node& node, std::uint16_t index, std::uint8_t sub, SdoError::Kind kind,
                           std::uint32_t code, bool send_abort, const std::string& what) {
  if (send_abort) bus_.send(sdo_frame(node.id, kSdoAbort, index, sub, code));
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (kind == SdoError::Kind::kAbort) ++counters_.sdo_aborts;
    if (kind == SdoError::Kind::kTimeout) ++counters_.sdo_timeouts;
  }
  SdoResult r;
  SdoError e;
  e.kind = kind;
  e.abort_code = code;
  e.message = "node " + std::to_string(node.id) + " SDO " + hex(index, 4) + ":" + hex(sub, 2).substr(2) + ": " + what;
  if (code) e.message += " " + hex(code, 8) + " (" + sdo_abort_text(code) + ")";
  r.error = std::move(e);
  return r;
}

namespace {
bool matches(const can_frame& a, std::uint16_t index, std::uint8_t sub) {
  return get_le(a.data + 1, 2) == index && a.data[3] == sub;
}
}  // namespace

SdoResult Master::upload(std::uint8_t id, std::uint16_t index, std::uint8_t sub) {
  Node* node = find(id);
  if (!node) {
    SdoResult r;
    r.error = SdoError{SdoError::Kind::kProtocol, 0, "SDO upload: node " + std::to_string(id) + " is not configured"};
    return r;
  }
  std::lock_guard<std::mutex> transfer(node->sdo_transfer);
  using K = SdoError::Kind;
  can_frame ans{};
  std::error_code ec;
  if (!exchange(*node, sdo_frame(id, kSdoCcsUploadInitiate, index, sub, 0), ans, ec)) {
    if (ec) return sdo_fail(*node, index, sub, K::kBus, 0, false, "upload request not sent: " + ec.message());
    return sdo_fail(*node, index, sub, K::kTimeout, static_cast<std::uint32_t>(SdoAbort::kTimeout), true, "upload timed out: abort");
  }
  if (ans.data[0] == kSdoAbort) return sdo_fail(*node, index, sub, K::kAbort, get_le(ans.data + 4, 4), false, "upload aborted by the node:");
  if ((ans.data[0] & 0xE0) != kSdoScsUploadInitiate || !matches(ans, index, sub)) {
    return sdo_fail(*node, index, sub, K::kProtocol, static_cast<std::uint32_t>(SdoAbort::kUnknownCommand), true, "unexpected upload answer: abort");
  }
  SdoResult r;
  const bool expedited = ans.data[0] & 0x02;
  const bool size_indicated = ans.data[0] & 0x01;
  if (expedited) {
    const std::size_t n = size_indicated ? 4 - ((ans.data[0] >> 2) & 0x03) : 4;
    r.data.assign(ans.data + 4, ans.data + 4 + n);
    return r;
  }
  const std::uint32_t size = size_indicated ? get_le(ans.data + 4, 4) : 0;
  std::uint8_t toggle = 0;
  while (true) {
    can_frame seg = sdo_frame(id, static_cast<std::uint8_t>(kSdoCcsUploadSegment | (toggle << 4)), 0, 0, 0);
    std::fill(seg.data + 1, seg.data + 8, 0);
    if (!exchange(*node, seg, ans, ec)) {
      if (ec) return sdo_fail(*node, index, sub, K::kBus, 0, false, "upload segment request not sent: " + ec.message());
      return sdo_fail(*node, index, sub, K::kTimeout, static_cast<std::uint32_t>(SdoAbort::kTimeout), true, "upload segment timed out: abort");
    }
    if (ans.data[0] == kSdoAbort) return sdo_fail(*node, index, sub, K::kAbort, get_le(ans.data + 4, 4), false, "upload aborted by the node:");
    if ((ans.data[0] & 0xE0) != kSdoScsUploadSegment) {
      return sdo_fail(*node, index, sub, K::kProtocol, static_cast<std::uint32_t>(SdoAbort::kUnknownCommand), true, "unexpected upload segment: abort");
    }
    if (((ans.data[0] >> 4) & 1) != toggle) {
      return sdo_fail(*node, index, sub, K::kProtocol, static_cast<std::uint32_t>(SdoAbort::kToggleBit), true, "upload segment with a wrong toggle bit: abort");
    }
    const std::size_t n = 7 - ((ans.data[0] >> 1) & 0x07);
    r.data.insert(r.data.end(), ans.data + 1, ans.data + 1 + n);
    if (ans.data[0] & 0x01) break;
    if (r.data.size() > (1u << 20)) {
      return sdo_fail(*node, index, sub, K::kProtocol, static_cast<std::uint32_t>(SdoAbort::kLengthTooHigh), true, "upload longer than 1 MiB: abort");
    }
    toggle ^= 1;
  }
  if (size_indicated && r.data.size() != size) {
    return sdo_fail(*node, index, sub, K::kProtocol, 0, false,
                    "upload of " + std::to_string(r.data.size()) + " bytes, the node announced " + std::to_string(size));
  }
  return r;
}

SdoResult Master::download(std::uint8_t id, std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data) {
  Node* node = find(id);
  if (!node) {
    SdoResult r;
    r.error = SdoError{SdoError::Kind::kProtocol, 0, "SDO download: node " + std::to_string(id) + " is not configured"};
    return r;
  }
  std::lock_guard<std::mutex> transfer(node->sdo_transfer);
  using K = SdoError::Kind;
  can_frame req{};
  if (data.size() <= 4 && !data.empty()) {
    const auto n = static_cast<std::uint8_t>(4 - data.size());
    req = sdo_frame(id, static_cast<std::uint8_t>(kSdoCcsDownloadInitiate | (n << 2) | 0x03), index, sub, 0);
    std::copy(data.begin(), data.end(), req.data + 4);
  } else {
    req = sdo_frame(id, kSdoCcsDownloadInitiate | 0x01, index, sub, static_cast<std::uint32_t>(data.size()));
  }
  can_frame ans{};
  std::error_code ec;
  if (!exchange(*node, req, ans, ec)) {
    if (ec) return sdo_fail(*node, index, sub, K::kBus, 0, false, "download request not sent: " + ec.message());
    return sdo_fail(*node, index, sub, K::kTimeout, static_cast<std::uint32_t>(SdoAbort::kTimeout), true, "download timed out: abort");
  }
  if (ans.data[0] == kSdoAbort) return sdo_fail(*node, index, sub, K::kAbort, get_le(ans.data + 4, 4), false, "download aborted by the node:");
  if (ans.data[0] != kSdoScsDownloadInitiate || !matches(ans, index, sub)) {
    return sdo_fail(*node, index, sub, K::kProtocol, static_cast<std::uint32_t>(SdoAbort::kUnknownCommand), true, "unexpected download answer: abort");
  }
  if (data.size() <= 4 && !data.empty()) return {};
  std::size_t pos = 0;
  std::uint8_t toggle = 0;
  do {
    const std::size_t n = std::min<std::size_t>(7, data.size() - pos);
    const bool last = pos + n == data.size();
    can_frame seg{};
    seg.can_id = kSdoRxBase + id;
    seg.can_dlc = 8;
    seg.data[0] = static_cast<std::uint8_t>(kSdoCcsDownloadSegment | (toggle << 4) | ((7 - n) << 1) | (last ? 1 : 0));
    std::copy(data.begin() + static_cast<std::ptrdiff_t>(pos), data.begin() + static_cast<std::ptrdiff_t>(pos + n), seg.data + 1);
    if (!exchange(*node, seg, ans, ec)) {
      if (ec) return sdo_fail(*node, index, sub, K::kBus, 0, false, "download segment not sent: " + ec.message());
      return sdo_fail(*node, index, sub, K::kTimeout, static_cast<std::uint32_t>(SdoAbort::kTimeout), true, "download segment timed out: abort");
    }
    if (ans.data[0] == kSdoAbort) return sdo_fail(*node, index, sub, K::kAbort, get_le(ans.data + 4, 4), false, "download aborted by the node:");
    if ((ans.data[0] & 0xE0) != kSdoScsDownloadSegment) {
      return sdo_fail(*node, index, sub, K::kProtocol, static_cast<std::uint32_t>(SdoAbort::kUnknownCommand), true, "unexpected download segment answer: abort");
    }
    if (((ans.data[0] >> 4) & 1) != toggle) {
      return sdo_fail(*node, index, sub, K::kProtocol, static_cast<std::uint32_t>(SdoAbort::kToggleBit), true, "download segment answer with a wrong toggle bit: abort");
    }
    pos += n;
    toggle ^= 1;
  } while (pos < data.size());
  return {};
}

SdoResult Master::read(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::size_t bytes, std::uint32_t& value) {
  SdoResult r = upload(node, index, sub);
  if (!r.ok()) return r;
  if (r.data.size() != bytes) {
    r.error = SdoError{SdoError::Kind::kProtocol, 0,
                       "node " + std::to_string(node) + " SDO " + hex(index, 4) + ":" + hex(sub, 2).substr(2) + ": " +
                           std::to_string(r.data.size()) + " bytes, expected " + std::to_string(bytes)};
    return r;
  }
  value = get_le(r.data.data(), bytes);
  return r;
}

SdoResult Master::configure_pdo(std::uint8_t node, bool tpdo, const PdoConfig& pdo) {
  const auto comm = static_cast<std::uint16_t>((tpdo ? kTpdoCommunicationBase : kRpdoCommunicationBase) + pdo.number - 1);
  const auto map = static_cast<std::uint16_t>((tpdo ? kTpdoMappingBase : kRpdoMappingBase) + pdo.number - 1);
  const std::uint32_t cob_id = pdo.cob_id_base + node;
  SdoResult r = write<std::uint32_t>(node, comm, 1, cob_id | kPdoInvalid);
  if (!r.ok()) return r;
  if (!(r = write<std::uint8_t>(node, map, 0, 0)).ok()) return r;
  for (std::size_t i = 0; i < pdo.entries.size(); ++i) {
    if (!(r = write<std::uint32_t>(node, map, static_cast<std::uint8_t>(i + 1), pdo.entries[i])).ok()) return r;
  }
  if (!(r = write<std::uint8_t>(node, map, 0, static_cast<std::uint8_t>(pdo.entries.size()))).ok()) return r;
  if (!(r = write<std::uint8_t>(node, comm, 2, pdo.transmission_type)).ok()) return r;
  return write<std::uint32_t>(node, comm, 1, cob_id);
}

// ---- SYNC ----

std::error_code Master::send_sync(api::Time* t_sent) {
  can_frame f{};
  f.can_id = kSync;
  f.can_dlc = 0;
  const api::Time t = config_.clock();
  const std::error_code ec = bus_.send(f);
  std::lock_guard<std::mutex> lock(mutex_);
  if (ec) {
    ++counters_.sync_errors;
  } else {
    ++counters_.syncs;
    last_sync_ = t;
  }
  if (t_sent) *t_sent = t;
  return ec;
}

void Master::start_sync(std::chrono::nanoseconds period, SyncHandler on_sync) {
  start_periodic(period, [this, on_sync = std::move(on_sync)] {
    api::Time t{};
    if (send_sync(&t)) return;
    const std::uint64_t k = sync_counter_++;
    if (on_sync) on_sync(t, k);
  });
}

void Master::start_periodic(std::chrono::nanoseconds period, std::function<void()> tick) {
  stop_sync();
  {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    sync_stop_ = false;
  }
  sync_thread_ = std::thread([this, period, tick = std::move(tick)] {
    using clock = std::chrono::steady_clock;
    auto deadline = clock::now() + period;
    std::unique_lock<std::mutex> lock(sync_mutex_);
    while (true) {
      // Absolute deadlines: the grid does not drift with the work done each period.
      if (sync_cv_.wait_until(lock, deadline, [&] { return sync_stop_; })) return;
      lock.unlock();
      tick();
      deadline += period;
      const auto now = clock::now();
      if (now >= deadline) {  // missed one or more periods: skip them, keep the grid
        const auto missed = (now - deadline) / period + 1;
        deadline += missed * period;
        std::lock_guard<std::mutex> c(mutex_);
        counters_.sync_overruns += static_cast<std::uint64_t>(missed);
      }
      lock.lock();
    }
  });
}

void Master::stop_sync() {
  {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    sync_stop_ = true;
  }
  sync_cv_.notify_all();
  if (sync_thread_.joinable()) sync_thread_.join();
}

api::Time Master::last_sync_time() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_sync_;
}

MasterCounters Master::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counters_;
}

}  // namespace drive::canopen
