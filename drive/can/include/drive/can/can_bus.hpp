#pragma once
/// @file
/// One interface over Linux `struct can_frame` for every transport: SocketCAN, the in-process
/// virtual bus, the UDP tunnel. Frames come in on the transport's own receive thread through a
/// handler; send() never blocks for long and reports I/O trouble as an error_code.

#include <linux/can.h>

#include <cstdint>
#include <functional>
#include <string>
#include <system_error>

#include "api/time.hpp"

namespace drive {

/// Where stamps come from: the daemon's one time base (sim time in simulation).
using Clock = std::function<api::Time()>;
/// CLOCK_MONOTONIC as an api::Time: the default clock.
api::Time steady_now();

/// Something about the bus itself rather than a frame.
struct BusEvent {
  enum class Kind : std::uint8_t {
    kErrorFrame,    ///< the controller reported a CAN error frame (detail says which)
    kBusOff,        ///< the controller went bus-off: nothing can be sent
    kRestarted,     ///< back from bus-off
    kIoError,       ///< a socket error (detail has the message)
    kDatagramLost,  ///< UDP tunnel: a sequence gap, datagrams lost on the way
    kMalformed,     ///< a frame or datagram that could not be decoded, dropped
  };
  Kind kind = Kind::kIoError;
  std::string detail;
  api::Time t;
};

/// Counters of one bus endpoint.
struct CanBusStats {
  std::uint64_t tx_frames = 0;
  std::uint64_t rx_frames = 0;
  std::uint64_t tx_errors = 0;   ///< send() calls that failed
  std::uint64_t rx_errors = 0;   ///< receive-side I/O errors
  std::uint64_t error_frames = 0;
  std::uint64_t lost = 0;        ///< frames known lost (UDP sequence gaps, full queues)
  std::uint64_t malformed = 0;
  std::uint64_t late = 0;        ///< UDP tunnel: datagrams behind the sequence (reordered), dropped
  bool bus_off = false;
};

class CanBus {
 public:
  using FrameHandler = std::function<void(const can_frame& frame, api::Time t_rx)>;
  using EventHandler = std::function<void(const BusEvent& event)>;

  virtual ~CanBus() = default;
  CanBus() = default;
  CanBus(const CanBus&) = delete;
  CanBus& operator=(const CanBus&) = delete;

  /// Set before start(); called on the bus's receive thread, one at a time, in arrival order.
  virtual void set_handlers(FrameHandler on_frame, EventHandler on_event) = 0;
  /// Starts receiving. Returns an error (and stays stopped) when the transport cannot start.
  virtual std::error_code start() = 0;
  /// Stops receiving and joins the receive thread; no handler runs after it returns.
  virtual void stop() = 0;
  /// Queues one frame for the bus. Thread-safe. An error when it cannot (bus-off, socket error,
  /// not started); the frame is then not sent.
  virtual std::error_code send(const can_frame& frame) = 0;
  virtual CanBusStats stats() const = 0;
  /// A name for logs: "can0", "virtual:node3", "udp:127.0.0.1:20000".
  virtual std::string name() const = 0;
  /// A readable account of the last failure of start() or send(), e.g. "CAN interface 'can7' not
  /// found (ip link show can7)"; empty when nothing failed or the transport says nothing more than
  /// its error_code.
  virtual std::string last_error() const { return {}; }
};

/// A data frame with an 11-bit id and up to 8 bytes.
can_frame make_frame(std::uint32_t id, std::initializer_list<std::uint8_t> data);
/// "0x181 [3] 27 06 03": for log lines.
std::string to_string(const can_frame& frame);

}  // namespace drive
