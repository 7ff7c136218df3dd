#pragma once
/// @file
/// A CANopen (CiA 301) master subset on one CanBus: NMT commands, a heartbeat consumer per node
/// (0x1016 semantics), boot-up detection, an SDO client (expedited and segmented, both ways, with
/// toggle checks, time-outs and readable abort codes), a SYNC producer on its own thread with
/// absolute steady-clock deadlines, and the PDO configuration sequence of CiA 301.
///
/// Threads: frames arrive on the bus's receive thread; SDO calls block the calling thread (never
/// call them from a handler); the SYNC producer owns one thread. Handlers are called without the
/// master's lock held.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <span>
#include <thread>
#include <vector>

#include "drive/can/can_bus.hpp"
#include "drive/pdo_layout.hpp"
#include "drive/protocol.hpp"
#include "drive/sdo.hpp"

namespace drive::canopen {

struct MasterConfig {
  std::vector<std::uint8_t> node_ids;  ///< the nodes this master talks to (1-127)
  /// Heartbeat consumer time per node (as 0x1016): no heartbeat within it -> node lost.
  std::chrono::milliseconds heartbeat_consumer_time{300};  ///< (default: 300 ms)
  std::chrono::milliseconds sdo_timeout{200};  ///< per SDO request/answer (default: 200 ms)
  Clock clock = steady_now;  ///< stamps for heartbeats and SYNCs (the daemon's time base)
};

/// What the heartbeat consumer knows about one node.
struct NodeStatus {
  std::uint8_t id = 0;
  protocol::NmtState nmt = protocol::NmtState::kBootUp;
  bool seen = false;     ///< any heartbeat or boot-up received
  bool lost = false;     ///< no heartbeat within the consumer time (latched until the next one)
  api::Time last_heartbeat;
  std::uint64_t heartbeats = 0;
  std::uint64_t boot_ups = 0;
};

struct MasterCounters {
  std::uint64_t unknown_frames = 0;   ///< ids no handler claimed
  std::uint64_t malformed = 0;        ///< heartbeat/EMCY/SDO frames too short
  std::uint64_t unexpected_sdo = 0;   ///< SDO answers with no transfer waiting
  std::uint64_t sdo_aborts = 0;       ///< transfers aborted by a server
  std::uint64_t sdo_timeouts = 0;
  std::uint64_t syncs = 0;
  std::uint64_t sync_errors = 0;      ///< SYNC sends that failed
  std::uint64_t sync_overruns = 0;    ///< periods skipped because the thread woke too late
  std::uint64_t bus_events = 0;
};

class Master {
 public:
  enum class NodeEvent : std::uint8_t { kBootUp, kLost, kRecovered, kStateChanged };
  using NodeEventHandler = std::function<void(std::uint8_t node, NodeEvent event, const NodeStatus& status)>;
  /// EMCY: error code (u16), error register (u8), the 5 manufacturer bytes.
  using EmcyHandler = std::function<void(std::uint8_t node, std::uint16_t code, std::uint8_t reg, api::Time t)>;
  /// Every other frame (PDOs): returns true when it claimed the frame, false -> counted unknown.
  using FrameHandler = std::function<bool(const can_frame& frame, api::Time t)>;
  using BusEventHandler = std::function<void(const BusEvent& event)>;
  /// Called on the SYNC thread right after each SYNC is sent, with its send time and counter.
  using SyncHandler = std::function<void(api::Time t_sync, std::uint64_t counter)>;

  /// Throws std::invalid_argument on node ids outside 1-127.
  Master(CanBus& bus, MasterConfig config);
  ~Master();
  Master(const Master&) = delete;
  Master& operator=(const Master&) = delete;

  /// Set before start().
  void set_handlers(NodeEventHandler on_node, EmcyHandler on_emcy, FrameHandler on_frame,
                    BusEventHandler on_bus);
  /// Installs the receive handlers and starts the bus.
  std::error_code start();
  /// Stops the SYNC thread and the bus.
  void stop();

  // ---- NMT ----
  /// Sends an NMT command to `node` (0 = all nodes).
  std::error_code nmt(protocol::NmtCommand command, std::uint8_t node);
  /// Waits (real time) until `node` sends a boot-up message counted after `boot_ups_before`.
  bool wait_boot_up(std::uint8_t node, std::uint64_t boot_ups_before, std::chrono::milliseconds timeout);
  /// Waits (real time) until `node` has been seen (heartbeat or boot-up).
  bool wait_seen(std::uint8_t node, std::chrono::milliseconds timeout);
  NodeStatus node_status(std::uint8_t node) const;
  /// The heartbeat consumer's check: marks nodes whose last heartbeat is older than the consumer
  /// time as lost and reports them (kLost). Call it periodically (the driver does on each SYNC).
  /// Only nodes that were seen are checked. Returns the nodes newly lost.
  std::vector<std::uint8_t> check_heartbeats(api::Time now);
  /// (Re)starts the consumer window of `node` now: call it once the node's producer heartbeat
  /// time is configured, so that the time spent configuring other nodes is not taken for a loss.
  void expect_heartbeat(std::uint8_t node);

  // ---- SDO client (blocking; one transfer per node at a time; never from a bus handler) ----
  SdoResult upload(std::uint8_t node, std::uint16_t index, std::uint8_t sub);
  SdoResult download(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data);
  /// Typed download of an unsigned/signed integer of sizeof(T) bytes, little-endian.
  template <typename T>
  SdoResult write(std::uint8_t node, std::uint16_t index, std::uint8_t sub, T value) {
    std::uint8_t b[sizeof(T)];
    put_le(b, static_cast<std::uint32_t>(value), sizeof(T));
    return download(node, index, sub, std::span<const std::uint8_t>(b, sizeof(T)));
  }
  /// Typed upload; an error when the answer has another length.
  SdoResult read(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::size_t bytes, std::uint32_t& value);

  /// Configures one PDO exactly as CiA 301 requires: COB-ID sub 1 with bit 31 set (invalid),
  /// mapping sub 0 = 0, mapping sub 1..n, mapping sub 0 = n, transmission type (sub 2), COB-ID
  /// without bit 31 (valid). Stops at the first error.
  SdoResult configure_pdo(std::uint8_t node, bool tpdo, const PdoConfig& pdo);

  // ---- SYNC producer ----
  /// Sends one SYNC now; returns its send time through t_sent.
  std::error_code send_sync(api::Time* t_sent = nullptr);
  /// Starts the SYNC thread: SYNC at t0 + k * period (sleep_until on steady_clock), then
  /// on_sync. A period that is missed entirely is skipped (counted), never bunched.
  void start_sync(std::chrono::nanoseconds period, SyncHandler on_sync);
  /// The same thread and deadlines, but `tick` does the sending itself (calling send_sync()):
  /// for owners that must order the SYNC with their own state, as the driver does.
  void start_periodic(std::chrono::nanoseconds period, std::function<void()> tick);
  void stop_sync();
  /// Send time of the last SYNC (zero before the first).
  api::Time last_sync_time() const;

  MasterCounters counters() const;
  CanBus& bus() { return bus_; }
  const MasterConfig& config() const { return config_; }

 private:
  struct Node;
  Node* find(std::uint8_t id) const;
  void on_frame(const can_frame& frame, api::Time t_rx);
  void on_bus_event(const BusEvent& event);
  SdoResult sdo_fail(Node& node, std::uint16_t index, std::uint8_t sub, SdoError::Kind kind,
                     std::uint32_t code, bool send_abort, const std::string& what);
  bool exchange(Node& node, const can_frame& request, can_frame& answer, std::error_code& ec);

  CanBus& bus_;
  MasterConfig config_;
  std::map<std::uint8_t, std::unique_ptr<Node>> nodes_;  // fixed after construction
  NodeEventHandler on_node_;
  EmcyHandler on_emcy_;
  FrameHandler on_other_;
  BusEventHandler on_bus_;

  mutable std::mutex mutex_;  // guards the Node fields (not their sdo_transfer mutex), counters_
  std::condition_variable changed_;
  MasterCounters counters_;
  api::Time last_sync_;

  std::thread sync_thread_;
  std::mutex sync_mutex_;
  std::condition_variable sync_cv_;
  bool sync_stop_ = false;
  std::atomic<std::uint64_t> sync_counter_{0};
};

}  // namespace drive::canopen
