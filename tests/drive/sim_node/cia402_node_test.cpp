// The simulated CiA 402 node, driven with raw frames over a VirtualBus. Most tests use a manual
// clock and step the model by hand (run_thread = false), so what they check is deterministic;
// the one threaded test only waits, with generous time-outs.
#include "drive/sim/cia402_node.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <climits>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "drive/can/virtual_bus.hpp"

namespace drive::sim {
namespace {

namespace p = drive::protocol;
using p::DriveState;
using p::NmtState;

constexpr std::uint8_t kId = 5;
constexpr auto kTimeout = std::chrono::seconds(10);

struct Rx {
  can_frame frame;
  std::int64_t clock_ns;  // the manual clock when the frame arrived
};

struct SdoResult {
  bool ok = false;
  std::uint32_t abort = 0;
  std::vector<std::uint8_t> data;
  std::uint32_t u32() const {
    std::uint32_t v = 0;
    for (std::size_t i = 0; i < data.size() && i < 4; ++i) v |= static_cast<std::uint32_t>(data[i]) << (8 * i);
    return v;
  }
};

std::uint32_t abort_code(p::SdoAbort a) { return static_cast<std::uint32_t>(a); }

std::vector<std::uint8_t> le(std::uint32_t v, std::size_t n) {
  std::vector<std::uint8_t> out(n);
  for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<std::uint8_t>(v >> (8 * i));
  return out;
}

can_frame frame_of(std::uint32_t id, const std::vector<std::uint8_t>& bytes) {
  can_frame f = make_frame(id, {});
  f.can_dlc = static_cast<std::uint8_t>(bytes.size());
  std::memcpy(f.data, bytes.data(), bytes.size());
  return f;
}

/// A bus with the node on one endpoint and the test as the master on another.
class Harness {
 public:
  explicit Harness(Cia402NodeOptions options = {}, bool manual = true) {
    options.node_id = options.node_id == 1 ? kId : options.node_id;
    if (manual) {
      options.clock = [this] { return api::Time::from_ns(now_ns_.load()); };
      options.run_thread = false;
    }
    manual_ = manual;
    node = std::make_unique<Cia402Node>(options, [this](const can_frame& f) { return node_ep_->send(f); });
    node_ep_->set_handlers([this](const can_frame& f, api::Time t) { node->handle_frame(f, t); }, nullptr);
    master_->set_handlers(
        [this](const can_frame& f, api::Time) {
          std::lock_guard<std::mutex> lock(m_);
          rx_.push_back({f, now_ns_.load()});
          cv_.notify_all();
        },
        nullptr);
    EXPECT_FALSE(master_->start());
    EXPECT_FALSE(node_ep_->start());
    node->start();
    bus_.flush();
  }
  ~Harness() {
    node_ep_->stop();
    node->stop();
  }

  std::uint8_t id() const { return node->options().node_id; }

  /// Advances the manual clock 1 ms at a time, stepping the node each time.
  void advance_ms(int ms) {
    for (int i = 0; i < ms; ++i) {
      now_ns_ += 1'000'000;
      node->step_to(api::Time::from_ns(now_ns_.load()));
      bus_.flush();
    }
  }
  std::int64_t now_ns() const { return now_ns_.load(); }

  void send(const can_frame& f) {
    ASSERT_FALSE(master_->send(f));
    bus_.flush();
  }
  void nmt(p::NmtCommand cmd, std::uint8_t node_id) { send(make_frame(p::kNmt, {static_cast<std::uint8_t>(cmd), node_id})); }
  void sync() { send(make_frame(p::kSync, {})); }

  /// Removes and returns every received frame with this id.
  std::vector<Rx> take(std::uint32_t id) {
    std::lock_guard<std::mutex> lock(m_);
    std::vector<Rx> out, keep;
    for (auto& r : rx_) ((r.frame.can_id == id) ? out : keep).push_back(r);
    rx_ = std::move(keep);
    return out;
  }
  /// Waits for (and removes) the first frame with this id.
  std::optional<can_frame> wait_for(std::uint32_t id) {
    std::unique_lock<std::mutex> lock(m_);
    std::optional<can_frame> got;
    cv_.wait_for(lock, kTimeout, [&] {
      for (auto it = rx_.begin(); it != rx_.end(); ++it) {
        if (it->frame.can_id == id) {
          got = it->frame;
          rx_.erase(it);
          return true;
        }
      }
      return false;
    });
    return got;
  }
  /// Waits until `n` frames with this id have arrived (not removed).
  bool wait_count(std::uint32_t id, std::size_t n) {
    std::unique_lock<std::mutex> lock(m_);
    return cv_.wait_for(lock, kTimeout, [&] {
      std::size_t c = 0;
      for (auto& r : rx_) c += r.frame.can_id == id;
      return c >= n;
    });
  }

  /// One SDO request, its answer.
  std::optional<can_frame> sdo_exchange(const std::vector<std::uint8_t>& request) {
    std::vector<std::uint8_t> req = request;
    req.resize(8, 0);
    send(frame_of(p::kSdoRxBase + id(), req));
    return wait_for(p::kSdoTxBase + id());
  }

  SdoResult upload(std::uint16_t index, std::uint8_t sub) {
    SdoResult r;
    auto a = sdo_exchange({p::kSdoCcsUploadInitiate, static_cast<std::uint8_t>(index),
                           static_cast<std::uint8_t>(index >> 8), sub});
    if (!a) return r;
    if (a->data[0] == p::kSdoAbort) return abort_of(*a);
    if ((a->data[0] & 0xE0) != p::kSdoScsUploadInitiate) return r;
    if (a->data[0] & 0x02) {  // expedited
      const std::size_t n = (a->data[0] & 0x01) ? 4u - ((a->data[0] >> 2) & 3) : 4u;
      r.data.assign(a->data + 4, a->data + 4 + n);
      r.ok = true;
      return r;
    }
    const std::uint32_t size = a->data[4] | (a->data[5] << 8) | (a->data[6] << 16) | (static_cast<std::uint32_t>(a->data[7]) << 24);
    bool toggle = false;
    while (true) {
      auto s = sdo_exchange({static_cast<std::uint8_t>(p::kSdoCcsUploadSegment | (toggle ? 0x10 : 0))});
      if (!s) return r;
      if (s->data[0] == p::kSdoAbort) return abort_of(*s);
      EXPECT_EQ((s->data[0] & 0x10) != 0, toggle);
      const std::size_t n = 7u - ((s->data[0] >> 1) & 7);
      r.data.insert(r.data.end(), s->data + 1, s->data + 1 + n);
      toggle = !toggle;
      if (s->data[0] & 0x01) break;
    }
    EXPECT_EQ(r.data.size(), size);
    r.ok = true;
    return r;
  }

  SdoResult download(std::uint16_t index, std::uint8_t sub, const std::vector<std::uint8_t>& bytes,
                     bool force_segmented = false) {
    SdoResult r;
    const auto lo = static_cast<std::uint8_t>(index), hi = static_cast<std::uint8_t>(index >> 8);
    if (bytes.size() <= 4 && !force_segmented) {
      std::vector<std::uint8_t> req = {static_cast<std::uint8_t>(p::kSdoCcsDownloadInitiate | ((4 - bytes.size()) << 2) | 0x03),
                                       lo, hi, sub};
      req.insert(req.end(), bytes.begin(), bytes.end());
      auto a = sdo_exchange(req);
      if (!a) return r;
      if (a->data[0] == p::kSdoAbort) return abort_of(*a);
      r.ok = a->data[0] == p::kSdoScsDownloadInitiate;
      return r;
    }
    std::vector<std::uint8_t> req = {static_cast<std::uint8_t>(p::kSdoCcsDownloadInitiate | 0x01), lo, hi, sub};
    const auto size = le(static_cast<std::uint32_t>(bytes.size()), 4);
    req.insert(req.end(), size.begin(), size.end());
    auto a = sdo_exchange(req);
    if (!a) return r;
    if (a->data[0] == p::kSdoAbort) return abort_of(*a);
    bool toggle = false;
    for (std::size_t at = 0; at < bytes.size(); at += 7) {
      const std::size_t n = std::min<std::size_t>(7, bytes.size() - at);
      const bool last = at + n == bytes.size();
      std::vector<std::uint8_t> seg = {static_cast<std::uint8_t>((toggle ? 0x10 : 0) | ((7 - n) << 1) | (last ? 1 : 0))};
      seg.insert(seg.end(), bytes.begin() + static_cast<std::ptrdiff_t>(at), bytes.begin() + static_cast<std::ptrdiff_t>(at + n));
      auto s = sdo_exchange(seg);
      if (!s) return r;
      if (s->data[0] == p::kSdoAbort) return abort_of(*s);
      EXPECT_EQ(s->data[0], p::kSdoScsDownloadSegment | (toggle ? 0x10 : 0));
      toggle = !toggle;
    }
    r.ok = true;
    return r;
  }

  void write_ok(std::uint16_t index, std::uint8_t sub, std::uint32_t v, std::size_t n) {
    const SdoResult r = download(index, sub, le(v, n));
    ASSERT_TRUE(r.ok) << std::hex << "write 0x" << index << " sub " << int(sub) << ": abort 0x" << r.abort;
  }
  std::uint32_t read_ok(std::uint16_t index, std::uint8_t sub) {
    const SdoResult r = upload(index, sub);
    EXPECT_TRUE(r.ok) << std::hex << "read 0x" << index << ": abort 0x" << r.abort;
    return r.u32();
  }
  void controlword(std::uint16_t cw) { write_ok(p::kControlword, 0, cw, 2); }
  /// Shutdown, switch on, enable operation in `mode`, NMT operational.
  void enable(std::int8_t mode) {
    nmt(p::NmtCommand::kStart, id());
    write_ok(p::kModesOfOperation, 0, static_cast<std::uint8_t>(mode), 1);
    controlword(p::controlword::kShutdown);
    controlword(p::controlword::kSwitchOn);
    controlword(p::controlword::kEnableOperation);
    ASSERT_EQ(node->status().state, DriveState::kOperationEnabled);
  }

  std::unique_ptr<Cia402Node> node;

 private:
  static SdoResult abort_of(const can_frame& f) {
    SdoResult r;
    r.abort = f.data[4] | (f.data[5] << 8) | (f.data[6] << 16) | (static_cast<std::uint32_t>(f.data[7]) << 24);
    return r;
  }

  std::atomic<std::int64_t> now_ns_{1'000'000'000};
  bool manual_ = true;
  VirtualBus bus_;
  std::unique_ptr<CanBus> master_ = bus_.open("master");
  std::unique_ptr<CanBus> node_ep_ = bus_.open("node");
  std::mutex m_;
  std::condition_variable cv_;
  std::vector<Rx> rx_;
};

Cia402NodeOptions project_layout() {
  Cia402NodeOptions o;
  o.project_pdo_defaults = true;
  return o;
}

std::uint32_t hb_id() { return p::kHeartbeatBase + kId; }

// ---------------------------------------------------------------- NMT and heartbeat

TEST(Cia402NodeTest, BootUpHeartbeatThenHeartbeatsAtThe1017Period) {
  Harness h;
  auto boot = h.take(hb_id());
  ASSERT_EQ(boot.size(), 1u);
  EXPECT_EQ(boot[0].frame.can_dlc, 1);
  EXPECT_EQ(boot[0].frame.data[0], 0x00);
  EXPECT_EQ(h.node->status().nmt, NmtState::kPreOperational);
  const std::int64_t t0 = h.now_ns();
  h.advance_ms(1000);
  auto beats = h.take(hb_id());
  ASSERT_EQ(beats.size(), 10u);
  for (std::size_t i = 0; i < beats.size(); ++i) {
    EXPECT_EQ(beats[i].frame.data[0], 0x7F);
    EXPECT_EQ(beats[i].clock_ns - t0, static_cast<std::int64_t>(i + 1) * 100'000'000);  // manual clock: exact
  }
  h.write_ok(p::kProducerHeartbeatTime, 0, 50, 2);
  h.advance_ms(1000);
  EXPECT_EQ(h.take(hb_id()).size(), 20u);
  h.write_ok(p::kProducerHeartbeatTime, 0, 0, 2);
  h.advance_ms(500);
  EXPECT_TRUE(h.take(hb_id()).empty());
}

TEST(Cia402NodeTest, ThreadedNodeSendsHeartbeatsOnItsOwn) {
  Cia402NodeOptions o;
  o.heartbeat_period = std::chrono::milliseconds(20);
  Harness h(o, /*manual=*/false);
  EXPECT_TRUE(h.wait_count(hb_id(), 4));  // boot-up + 3 heartbeats
  EXPECT_GE(h.node->status().counters.heartbeats_sent, 3u);
}

TEST(Cia402NodeTest, NmtTransitionsAndResets) {
  Harness h;
  h.take(hb_id());
  auto state_byte = [&] {
    h.advance_ms(100);
    auto beats = h.take(hb_id());
    return beats.empty() ? -1 : beats.back().frame.data[0];
  };
  h.nmt(p::NmtCommand::kStart, kId);
  EXPECT_EQ(state_byte(), 0x05);
  h.nmt(p::NmtCommand::kStop, 0);  // broadcast
  EXPECT_EQ(state_byte(), 0x04);
  // Stopped: no SDO answers.
  h.send(frame_of(p::kSdoRxBase + kId, {0x40, 0x00, 0x10, 0, 0, 0, 0, 0}));
  EXPECT_TRUE(h.take(p::kSdoTxBase + kId).empty());
  EXPECT_EQ(h.node->status().counters.sdo_ignored, 1u);
  h.nmt(p::NmtCommand::kPreOperational, kId);
  EXPECT_EQ(state_byte(), 0x7F);
  h.nmt(p::NmtCommand::kStart, kId + 1);  // another node's
  EXPECT_EQ(state_byte(), 0x7F);

  // Reset communication: 0x1017 back to its default, the application area kept.
  h.write_ok(p::kProducerHeartbeatTime, 0, 30, 2);
  h.write_ok(p::kProfileAcceleration, 0, 1234, 4);
  h.nmt(p::NmtCommand::kResetCommunication, kId);
  auto boot = h.take(hb_id());
  ASSERT_FALSE(boot.empty());
  EXPECT_EQ(boot.back().frame.data[0], 0x00);
  EXPECT_EQ(h.read_ok(p::kProducerHeartbeatTime, 0), 100u);
  EXPECT_EQ(h.read_ok(p::kProfileAcceleration, 0), 1234u);
  // Reset node: everything back.
  h.nmt(p::NmtCommand::kStart, kId);
  h.nmt(p::NmtCommand::kResetNode, 0);
  boot = h.take(hb_id());
  ASSERT_FALSE(boot.empty());
  EXPECT_EQ(boot.back().frame.data[0], 0x00);
  EXPECT_NE(h.read_ok(p::kProfileAcceleration, 0), 1234u);
  EXPECT_EQ(h.node->status().nmt, NmtState::kPreOperational);
  EXPECT_EQ(state_byte(), 0x7F);

  h.send(make_frame(p::kNmt, {0x01}));  // too short
  h.send(make_frame(p::kNmt, {0x33, kId}));  // unknown command
  EXPECT_EQ(h.node->status().counters.nmt_ignored, 2u);
}

// ---------------------------------------------------------------- SDO

TEST(Cia402NodeTest, SdoExpeditedReadAndWrite) {
  Harness h;
  EXPECT_EQ(h.read_ok(0x1000, 0), 0x00020192u);
  EXPECT_EQ(h.read_ok(p::kProducerHeartbeatTime, 0), 100u);
  EXPECT_EQ(h.read_ok(0x1018, 4), kId);
  h.write_ok(p::kProfileAcceleration, 0, 12345, 4);
  EXPECT_EQ(h.read_ok(p::kProfileAcceleration, 0), 12345u);
  h.write_ok(p::kTargetVelocity, 0, static_cast<std::uint32_t>(-777), 4);
  EXPECT_EQ(static_cast<std::int32_t>(h.read_ok(p::kTargetVelocity, 0)), -777);
  const SdoResult sw = h.upload(p::kStatusword, 0);
  ASSERT_TRUE(sw.ok);
  EXPECT_EQ(sw.data.size(), 2u);
  EXPECT_EQ(p::decode_statusword(static_cast<std::uint16_t>(sw.u32())), DriveState::kSwitchOnDisabled);
  EXPECT_TRUE(sw.u32() & p::kStatusRemote);
  EXPECT_EQ(h.upload(p::kModesDisplay, 0).data.size(), 1u);
}

TEST(Cia402NodeTest, SdoSegmentedUploadOfTheDeviceName) {
  Cia402NodeOptions o;
  o.device_name = "a simulated drive with a long name";
  Harness h(o);
  const SdoResult r = h.upload(0x1008, 0);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(std::string(r.data.begin(), r.data.end()), o.device_name);

  // A segment request with the wrong toggle bit is aborted.
  auto a = h.sdo_exchange({p::kSdoCcsUploadInitiate, 0x08, 0x10, 0});
  ASSERT_TRUE(a);
  EXPECT_EQ(a->data[0], p::kSdoScsUploadInitiate | 0x01);
  auto s = h.sdo_exchange({p::kSdoCcsUploadSegment | 0x10});
  ASSERT_TRUE(s);
  EXPECT_EQ(s->data[0], p::kSdoAbort);
  EXPECT_EQ(s->data[4] | (s->data[5] << 8) | (s->data[6] << 16) | (s->data[7] << 24),
            static_cast<int>(abort_code(p::SdoAbort::kToggleBit)));
  // A segment without a transfer is an unknown command.
  s = h.sdo_exchange({p::kSdoCcsUploadSegment});
  ASSERT_TRUE(s);
  EXPECT_EQ(s->data[0], p::kSdoAbort);
}

TEST(Cia402NodeTest, SdoSegmentedDownload) {
  Harness h;
  EXPECT_TRUE(h.download(p::kTargetVelocity, 0, le(4321, 4), /*force_segmented=*/true).ok);
  EXPECT_EQ(h.read_ok(p::kTargetVelocity, 0), 4321u);
  // A 6-byte value for a 4-byte object: aborted at the initiate.
  EXPECT_EQ(h.download(p::kTargetVelocity, 0, std::vector<std::uint8_t>(6, 1)).abort,
            abort_code(p::SdoAbort::kLengthTooHigh));
}

TEST(Cia402NodeTest, SdoAbortCodes) {
  Harness h;
  EXPECT_EQ(h.upload(0x2000, 0).abort, abort_code(p::SdoAbort::kNoObject));
  EXPECT_EQ(h.upload(p::kProducerHeartbeatTime, 1).abort, abort_code(p::SdoAbort::kNoSubindex));
  EXPECT_EQ(h.download(p::kStatusword, 0, le(1, 2)).abort, abort_code(p::SdoAbort::kReadOnly));
  EXPECT_EQ(h.download(0x1000, 0, le(1, 4)).abort, abort_code(p::SdoAbort::kReadOnly));
  EXPECT_EQ(h.download(p::kProfileAcceleration, 0, le(1, 2)).abort, abort_code(p::SdoAbort::kLengthTooLow));
  EXPECT_EQ(h.download(p::kControlword, 0, le(6, 4)).abort, abort_code(p::SdoAbort::kLengthTooHigh));
  EXPECT_EQ(h.download(p::kModesOfOperation, 0, le(42, 1)).abort, abort_code(p::SdoAbort::kValueRange));
  EXPECT_EQ(h.download(p::kProfileAcceleration, 0, le(0, 4)).abort, abort_code(p::SdoAbort::kValueTooLow));
  // Mapping changes while the PDO is valid (factory RPDO1 is valid, sub 0 = 1).
  EXPECT_EQ(h.download(p::kRpdoMappingBase, 0, le(0, 1)).abort, abort_code(p::SdoAbort::kUnsupportedAccess));
  EXPECT_EQ(h.download(p::kRpdoMappingBase, 1, le(p::mapping_entry(p::kTargetVelocity, 0, 32), 4)).abort,
            abort_code(p::SdoAbort::kUnsupportedAccess));
  // Invalid PDO but sub 0 still 1: entries stay locked.
  h.write_ok(p::kRpdoCommunicationBase, 1, (p::kRpdo1Base + kId) | p::kPdoInvalid, 4);
  EXPECT_EQ(h.download(p::kRpdoMappingBase, 1, le(p::mapping_entry(p::kTargetVelocity, 0, 32), 4)).abort,
            abort_code(p::SdoAbort::kUnsupportedAccess));
  // Changing the COB-ID of a valid PDO.
  EXPECT_EQ(h.download(p::kTpdoCommunicationBase, 1, le(0x3A0, 4)).abort, abort_code(p::SdoAbort::kValueRange));
  // Unknown command specifier.
  auto a = h.sdo_exchange({0xE0, 0x00, 0x10, 0});
  ASSERT_TRUE(a);
  EXPECT_EQ(a->data[0], p::kSdoAbort);
  EXPECT_GE(h.node->status().counters.sdo_aborts_sent, 11u);
  // A request that is not 8 bytes is ignored, not answered.
  h.send(make_frame(p::kSdoRxBase + kId, {0x40, 0x00, 0x10, 0x00}));
  EXPECT_TRUE(h.take(p::kSdoTxBase + kId).empty());
}

// ---------------------------------------------------------------- PDOs

TEST(Cia402NodeTest, RemapRpdoBySdoThenRpdoIsDecodedByTheNewMap) {
  Harness h;
  const std::uint32_t cob = p::kRpdo1Base + kId;
  // CiA 301 order: invalidate, sub 0 = 0, entries, sub 0 = n, validate.
  h.write_ok(p::kRpdoCommunicationBase, 1, cob | p::kPdoInvalid, 4);
  h.write_ok(p::kRpdoMappingBase, 0, 0, 1);
  // Not mappable into an RPDO, and too long: aborted.
  EXPECT_EQ(h.download(p::kRpdoMappingBase, 1, le(p::mapping_entry(p::kStatusword, 0, 16), 4)).abort,
            abort_code(p::SdoAbort::kCannotMapToPdo));
  h.write_ok(p::kRpdoMappingBase, 1, p::mapping_entry(p::kTargetVelocity, 0, 32), 4);
  h.write_ok(p::kRpdoMappingBase, 2, p::mapping_entry(p::kControlword, 0, 16), 4);
  h.write_ok(p::kRpdoMappingBase, 3, p::mapping_entry(p::kProfileAcceleration, 0, 32), 4);
  EXPECT_EQ(h.download(p::kRpdoMappingBase, 0, le(3, 1)).abort, abort_code(p::SdoAbort::kPdoTooLong));
  h.write_ok(p::kRpdoMappingBase, 0, 2, 1);
  h.write_ok(p::kRpdoCommunicationBase, 1, cob, 4);

  // Pre-operational: ignored.
  h.send(frame_of(cob, {0x10, 0x27, 0, 0, 0x06, 0x00}));
  EXPECT_EQ(h.node->status().counters.rpdos_not_operational, 1u);
  EXPECT_EQ(h.node->status().target_velocity, 0);

  h.nmt(p::NmtCommand::kStart, kId);
  h.send(frame_of(cob, {0x10, 0x27, 0, 0, 0x06, 0x00}));  // target 10000, shutdown
  NodeStatus s = h.node->status();
  EXPECT_EQ(s.counters.rpdos, 1u);
  EXPECT_EQ(s.target_velocity, 10000);
  EXPECT_EQ(s.controlword, 0x0006);
  EXPECT_EQ(s.state, DriveState::kReadyToSwitchOn);
  // Short: ignored and counted; long: the first bytes are used.
  h.send(frame_of(cob, {0x20, 0x4E, 0, 0, 0x07}));
  EXPECT_EQ(h.node->status().counters.rpdos_short, 1u);
  EXPECT_EQ(h.node->status().state, DriveState::kReadyToSwitchOn);
  h.send(frame_of(cob, {0x20, 0x4E, 0, 0, 0x07, 0x00, 0xAA, 0xBB}));
  s = h.node->status();
  EXPECT_EQ(s.counters.rpdos_long, 1u);
  EXPECT_EQ(s.target_velocity, 20000);
  EXPECT_EQ(s.state, DriveState::kSwitchedOn);
  EXPECT_EQ(h.read_ok(p::kRpdoMappingBase, 0), 2u);
  EXPECT_EQ(h.read_ok(p::kRpdoMappingBase, 1), p::mapping_entry(p::kTargetVelocity, 0, 32));
}

TEST(Cia402NodeTest, TpdosOnSyncCarryTheMappedObjects) {
  Cia402NodeOptions o = project_layout();
  o.initial_position_counts = 123456;
  Harness h(o);
  h.sync();  // pre-operational: nothing
  EXPECT_TRUE(h.take(p::kTpdo1Base + kId).empty());
  h.nmt(p::NmtCommand::kStart, kId);
  h.write_ok(p::kModesOfOperation, 0, 3, 1);
  h.sync();
  auto t1 = h.take(p::kTpdo1Base + kId);
  auto t2 = h.take(p::kTpdo2Base + kId);
  ASSERT_EQ(t1.size(), 1u);
  ASSERT_EQ(t2.size(), 1u);
  ASSERT_EQ(t1[0].frame.can_dlc, p::kTpdo1Length);
  const std::uint16_t sw = static_cast<std::uint16_t>(t1[0].frame.data[0] | (t1[0].frame.data[1] << 8));
  EXPECT_EQ(p::decode_statusword(sw), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(static_cast<std::int8_t>(t1[0].frame.data[2]), 3);
  ASSERT_EQ(t2[0].frame.can_dlc, p::kTpdo2Length);
  std::int32_t pos = 0, vel = 0;
  std::memcpy(&pos, t2[0].frame.data, 4);
  std::memcpy(&vel, t2[0].frame.data + 4, 4);
  EXPECT_EQ(pos, 123456);
  EXPECT_EQ(vel, 0);

  // Transmission type 2: every second SYNC.
  h.write_ok(p::kTpdoCommunicationBase + 1, 2, 2, 1);
  for (int i = 0; i < 6; ++i) h.sync();
  EXPECT_EQ(h.take(p::kTpdo2Base + kId).size(), 3u);
  EXPECT_EQ(h.take(p::kTpdo1Base + kId).size(), 6u);
  EXPECT_EQ(h.node->status().counters.syncs, 8u);  // one in pre-operational
}

// ---------------------------------------------------------------- CiA 402

TEST(Cia402NodeTest, StateMachineWalk) {
  Harness h;
  auto st = [&] { return h.node->status(); };
  EXPECT_EQ(st().state, DriveState::kSwitchOnDisabled);
  EXPECT_FALSE(st().statusword & p::kStatusVoltageEnabled);
  h.controlword(p::controlword::kSwitchOn);  // not allowed from switch on disabled
  EXPECT_EQ(st().state, DriveState::kSwitchOnDisabled);
  h.controlword(p::controlword::kShutdown);
  EXPECT_EQ(st().state, DriveState::kReadyToSwitchOn);
  EXPECT_EQ(st().statusword & 0x6F, 0x21);
  EXPECT_TRUE(st().statusword & p::kStatusVoltageEnabled);
  h.controlword(p::controlword::kSwitchOn);
  EXPECT_EQ(st().state, DriveState::kSwitchedOn);
  h.controlword(p::controlword::kEnableOperation);
  EXPECT_EQ(st().state, DriveState::kOperationEnabled);
  EXPECT_EQ(p::decode_statusword(static_cast<std::uint16_t>(h.read_ok(p::kStatusword, 0))), DriveState::kOperationEnabled);
  h.controlword(p::controlword::kDisableOperation);
  EXPECT_EQ(st().state, DriveState::kSwitchedOn);
  h.controlword(p::controlword::kEnableOperation);
  h.controlword(p::controlword::kQuickStop);
  EXPECT_EQ(st().state, DriveState::kQuickStopActive);
  EXPECT_EQ(st().statusword & 0x6F, 0x07);
  h.controlword(p::controlword::kEnableOperation);
  EXPECT_EQ(st().state, DriveState::kOperationEnabled);
  h.controlword(p::controlword::kShutdown);
  EXPECT_EQ(st().state, DriveState::kReadyToSwitchOn);
  h.controlword(p::controlword::kEnableOperation);  // 3 + 4 in one go
  EXPECT_EQ(st().state, DriveState::kOperationEnabled);
  h.controlword(p::controlword::kDisableVoltage);
  EXPECT_EQ(st().state, DriveState::kSwitchOnDisabled);
  EXPECT_EQ(st().counters.controlwords, 11u);
}

TEST(Cia402NodeTest, ProfileVelocityReachesTheTargetWithinTheProfileAcceleration) {
  Harness h;
  h.enable(p::kModeProfileVelocity);
  EXPECT_EQ(h.node->status().mode, p::kModeProfileVelocity);
  const double acc = 200000.0;  // counts/s^2
  h.write_ok(p::kProfileAcceleration, 0, static_cast<std::uint32_t>(acc), 4);
  h.write_ok(p::kTargetVelocity, 0, 40000, 4);
  double prev_demand = 0.0;
  bool reached = false;
  for (int ms = 0; ms < 2000 && !reached; ++ms) {
    h.advance_ms(1);
    const NodeStatus s = h.node->status();
    EXPECT_LE(s.demand_velocity_counts_s - prev_demand, acc * 1e-3 * 1.0001);
    EXPECT_LE(s.velocity_actual, 40000 + 400);
    prev_demand = s.demand_velocity_counts_s;
    reached = s.statusword & p::kStatusTargetReached;
  }
  ASSERT_TRUE(reached);
  const NodeStatus s = h.node->status();
  // 40000 / 200000 = 0.2 s of ramp plus the motor's lag: reached well after 0.2 s.
  EXPECT_GE(s.model_time.ns() - 1'000'000'000, 200'000'000);
  EXPECT_NEAR(s.velocity_actual, 40000, 400);
  // Halt: decelerates to zero, target reached again.
  h.controlword(p::controlword::kEnableOperation | p::controlword::kHalt);
  h.advance_ms(1500);
  EXPECT_NEAR(h.node->status().velocity_actual, 0, 20);
  EXPECT_TRUE(h.node->status().statusword & p::kStatusTargetReached);
}

TEST(Cia402NodeTest, CurrentLimitBoundsTheAcceleration) {
  Cia402NodeOptions o;
  Harness h(o);
  h.enable(p::kModeProfileVelocity);
  h.write_ok(p::kProfileAcceleration, 0, 2'000'000'000u, 4);
  h.write_ok(p::kTargetVelocity, 0, 300000, 4);
  const double a_max_counts = o.motor.max_acceleration_radps2() * o.encoder_counts_per_rev / 6.283185307179586;
  double prev_v = 0.0;
  bool limited = false;
  for (int ms = 0; ms < 500; ++ms) {
    h.advance_ms(1);
    const NodeStatus s = h.node->status();
    const double v = s.motor_velocity_radps * o.encoder_counts_per_rev / 6.283185307179586;
    EXPECT_LE(v - prev_v, a_max_counts * 1e-3 * 1.0001);
    EXPECT_LE(std::abs(s.current_a), o.motor.max_current_a * 1.0001);
    limited = limited || (s.statusword & 0x0800);
    prev_v = v;
  }
  EXPECT_TRUE(limited);
}

TEST(Cia402NodeTest, CyclicSyncVelocityTakesTheTargetAtEachSync) {
  Harness h(project_layout());
  h.enable(p::kModeCyclicSyncVelocity);
  h.write_ok(p::kTargetVelocity, 0, 5000, 4);
  h.advance_ms(20);
  EXPECT_EQ(h.node->status().demand_velocity_counts_s, 0.0);  // not before a SYNC
  h.sync();
  h.advance_ms(1);
  EXPECT_EQ(h.node->status().demand_velocity_counts_s, 5000.0);
  for (int i = 0; i < 30; ++i) {
    h.advance_ms(10);
    h.sync();
  }
  EXPECT_NEAR(h.node->status().velocity_actual, 5000, 50);
}

TEST(Cia402NodeTest, PositionCountsIntegrateTheVelocity) {
  Harness h;
  h.enable(p::kModeProfileVelocity);
  h.write_ok(p::kTargetVelocity, 0, 10000, 4);
  h.advance_ms(500);  // settle
  ASSERT_NEAR(h.node->status().velocity_actual, 10000, 5);
  const std::int32_t p0 = static_cast<std::int32_t>(h.read_ok(p::kPositionActual, 0));
  h.advance_ms(1000);
  const std::int32_t p1 = static_cast<std::int32_t>(h.read_ok(p::kPositionActual, 0));
  EXPECT_NEAR(p1 - p0, 10000, 10);
  EXPECT_NEAR(static_cast<std::int32_t>(h.read_ok(p::kVelocityActual, 0)), 10000, 5);
}

TEST(Cia402NodeTest, PositionWrapsAroundAt2To31) {
  Cia402NodeOptions o;
  o.initial_position_counts = INT32_MAX - 3000;
  Harness h(o);
  EXPECT_EQ(h.node->status().position_actual, INT32_MAX - 3000);
  h.enable(p::kModeProfileVelocity);
  h.write_ok(p::kTargetVelocity, 0, 20000, 4);
  h.advance_ms(1000);
  const std::int32_t pos = h.node->status().position_actual;
  EXPECT_LT(pos, INT32_MIN / 2);  // wrapped into the negative half
  // The difference in modular arithmetic is the distance travelled.
  const auto travelled = static_cast<std::int32_t>(static_cast<std::uint32_t>(pos) - static_cast<std::uint32_t>(INT32_MAX - 3000));
  EXPECT_GT(travelled, 10000);
  EXPECT_LT(travelled, 20000);
  // And backwards across the wrap again.
  h.write_ok(p::kTargetVelocity, 0, static_cast<std::uint32_t>(-40000), 4);
  h.advance_ms(2000);
  EXPECT_GT(h.node->status().position_actual, 0);
}

TEST(Cia402NodeTest, ExternalPlantDrivesThePositionAndGetsTheVelocity) {
  double plant_rad = 0.0;
  double last_command = 0.0;
  Cia402NodeOptions o;
  o.on_velocity = [&](double v) { last_command = v; };
  o.external_position_rad = [&] { return plant_rad; };
  Harness h(o);
  h.enable(p::kModeProfileVelocity);
  h.write_ok(p::kTargetVelocity, 0, 4096, 4);  // one motor revolution per second
  for (int ms = 0; ms < 1000; ++ms) {
    plant_rad += 0.5 * last_command * 1e-3;  // a plant that only makes half the speed
    h.advance_ms(1);
  }
  EXPECT_NEAR(last_command, 6.283185307179586, 0.05);
  const NodeStatus s = h.node->status();
  EXPECT_NEAR(s.position_actual, plant_rad * 4096 / 6.283185307179586, 2);
  EXPECT_NEAR(s.velocity_actual, 2048, 40);
}

// ---------------------------------------------------------------- fault injection

TEST(Cia402NodeTest, OverCurrentFaultSendsEmcyAndFaultResetClearsIt) {
  Harness h;
  h.enable(p::kModeProfileVelocity);
  h.write_ok(p::kTargetVelocity, 0, 20000, 4);
  h.advance_ms(300);
  h.node->inject_over_current();
  EXPECT_EQ(h.node->status().state, DriveState::kFaultReactionActive);
  h.advance_ms(1);
  auto emcy = h.take(p::kEmcyBase + kId);
  ASSERT_EQ(emcy.size(), 1u);
  EXPECT_EQ(emcy[0].frame.can_dlc, 8);
  EXPECT_EQ(emcy[0].frame.data[0] | (emcy[0].frame.data[1] << 8), p::kErrorOverCurrent);
  EXPECT_EQ(emcy[0].frame.data[2], 0x03);
  h.advance_ms(200);
  NodeStatus s = h.node->status();
  EXPECT_EQ(s.state, DriveState::kFault);
  EXPECT_EQ(p::decode_statusword(s.statusword), DriveState::kFault);
  EXPECT_EQ(h.read_ok(p::kErrorCode, 0), p::kErrorOverCurrent);
  EXPECT_EQ(h.read_ok(p::kErrorRegister, 0), 0x03u);
  // Commands other than fault reset do nothing; the reset needs a rising edge of bit 7.
  h.controlword(p::controlword::kEnableOperation);
  EXPECT_EQ(h.node->status().state, DriveState::kFault);
  h.controlword(p::controlword::kFaultReset);
  EXPECT_EQ(h.node->status().state, DriveState::kSwitchOnDisabled);
  EXPECT_EQ(h.read_ok(p::kErrorCode, 0), 0u);
  emcy = h.take(p::kEmcyBase + kId);
  ASSERT_EQ(emcy.size(), 1u);
  EXPECT_EQ(emcy[0].frame.data[0] | emcy[0].frame.data[1], 0);  // error reset
  h.controlword(0);
  h.controlword(p::controlword::kShutdown);
  EXPECT_EQ(h.node->status().state, DriveState::kReadyToSwitchOn);
}

TEST(Cia402NodeTest, PersistentOverCurrentTripsAgainOnFaultReset) {
  Harness h;
  h.nmt(p::NmtCommand::kStart, kId);
  h.node->inject_over_current(/*persistent=*/true);
  h.advance_ms(5);
  EXPECT_EQ(h.node->status().state, DriveState::kFault);
  h.controlword(p::controlword::kFaultReset);
  h.advance_ms(5);
  EXPECT_EQ(h.node->status().state, DriveState::kFault);
  EXPECT_EQ(h.take(p::kEmcyBase + kId).size(), 2u);
  h.node->clear_over_current();
  h.controlword(0);
  h.controlword(p::controlword::kFaultReset);
  EXPECT_EQ(h.node->status().state, DriveState::kSwitchOnDisabled);
}

TEST(Cia402NodeTest, HeartbeatStopKeepsTheNodeRunning) {
  Harness h;
  h.take(hb_id());
  h.node->set_heartbeat_paused(true);
  h.advance_ms(1000);
  EXPECT_TRUE(h.take(hb_id()).empty());
  EXPECT_EQ(h.read_ok(0x1000, 0), 0x00020192u);  // still answers
  h.node->set_heartbeat_paused(false);
  h.advance_ms(200);
  EXPECT_EQ(h.take(hb_id()).size(), 2u);
}

TEST(Cia402NodeTest, DelayedTpdosLeaveLate) {
  Harness h(project_layout());
  h.nmt(p::NmtCommand::kStart, kId);
  h.node->set_tpdo_delay(std::chrono::milliseconds(30));
  const std::int64_t t_sync = h.now_ns();
  h.sync();
  EXPECT_TRUE(h.take(p::kTpdo1Base + kId).empty());
  h.advance_ms(29);
  EXPECT_TRUE(h.take(p::kTpdo1Base + kId).empty());
  h.advance_ms(2);
  auto t1 = h.take(p::kTpdo1Base + kId);
  ASSERT_EQ(t1.size(), 1u);
  EXPECT_EQ(t1[0].clock_ns - t_sync, 30'000'000);
  EXPECT_EQ(h.take(p::kTpdo2Base + kId).size(), 1u);
}

TEST(Cia402NodeTest, IgnoredControlwordIsAcknowledgedButChangesNothing) {
  Harness h;
  h.node->set_ignore_controlword(true);
  h.controlword(p::controlword::kShutdown);  // acked
  EXPECT_EQ(h.node->status().state, DriveState::kSwitchOnDisabled);
  EXPECT_EQ(h.read_ok(p::kControlword, 0), p::controlword::kShutdown);
  EXPECT_EQ(h.node->status().counters.controlwords_ignored, 1u);
  h.node->set_ignore_controlword(false);
  h.controlword(p::controlword::kShutdown);
  EXPECT_EQ(h.node->status().state, DriveState::kReadyToSwitchOn);
  h.node->set_ignore_nmt(true);
  h.nmt(p::NmtCommand::kStart, kId);
  EXPECT_EQ(h.node->status().nmt, NmtState::kPreOperational);
}

TEST(Cia402NodeTest, TwoNodesOnOneHost) {
  VirtualBus bus;
  auto master = bus.open("master");
  auto shared = bus.open("nodes");
  std::mutex m;
  std::vector<std::uint32_t> ids;
  master->set_handlers(
      [&](const can_frame& f, api::Time) {
        std::lock_guard<std::mutex> lock(m);
        ids.push_back(f.can_id);
      },
      nullptr);
  ASSERT_FALSE(master->start());
  NodeHost host(*shared);
  Cia402NodeOptions a, b;
  a.node_id = 1;
  b.node_id = 2;
  a.run_thread = b.run_thread = false;
  host.add(a);
  host.add(b);
  ASSERT_FALSE(host.start());
  ASSERT_FALSE(master->send(make_frame(p::kSdoRxBase + 2, {0x40, 0x18, 0x10, 0x04, 0, 0, 0, 0})));
  bus.flush();
  host.stop();
  std::lock_guard<std::mutex> lock(m);
  EXPECT_EQ(std::count(ids.begin(), ids.end(), p::kHeartbeatBase + 1), 1);
  EXPECT_EQ(std::count(ids.begin(), ids.end(), p::kHeartbeatBase + 2), 1);
  EXPECT_EQ(std::count(ids.begin(), ids.end(), p::kSdoTxBase + 2), 1);
  EXPECT_EQ(std::count(ids.begin(), ids.end(), p::kSdoTxBase + 1), 0);
}

}  // namespace
}  // namespace drive::sim
