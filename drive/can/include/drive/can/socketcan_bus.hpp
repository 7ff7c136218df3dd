#pragma once
/// @file
/// SocketCAN: a PF_CAN raw socket on a named Linux interface (can0, vcan0, slcan0...), with
/// kernel receive filters, error frames decoded into BusEvents, kernel receive timestamps and a
/// non-blocking send. The receive thread polls the socket and an eventfd (for stop()).

#include <linux/can/error.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "drive/can/can_bus.hpp"

namespace drive {

/// One kernel receive filter: a frame passes when (frame.can_id & mask) == (id & mask).
/// Set CAN_INV_FILTER in `id` to invert it; include CAN_EFF_FLAG in both to match only extended
/// (or only standard) frames.
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;
};

struct SocketCanOptions {
  std::string interface = "can0";  ///< network interface name (default: can0)
  /// Receive filters, any of which lets a frame through; empty: every frame (default).
  std::vector<CanFilter> filters;
  /// Error classes (linux/can/error.h CAN_ERR_*) delivered as error frames; 0 disables them.
  /// Default: CAN_ERR_MASK, all of them (bus-off and restarts are only seen with their bits).
  can_err_mask_t error_mask = CAN_ERR_MASK;
  /// Also receive the frames this socket sent (CAN_RAW_RECV_OWN_MSGS). Default: off.
  bool receive_own_messages = false;
  /// Base of receive stamps: kernel stamps are moved onto it (see docs/drive.md).
  Clock clock = steady_now;
};

class SocketCanBus final : public CanBus {
 public:
  explicit SocketCanBus(SocketCanOptions options);
  ~SocketCanBus() override;

  void set_handlers(FrameHandler on_frame, EventHandler on_event) override;
  /// Opens and binds the socket and starts the receive thread. A missing interface gives
  /// std::errc::no_such_device and last_error() "CAN interface 'can7' not found (ip link show can7)".
  std::error_code start() override;
  void stop() override;
  /// Writes the frame without blocking: a full transmit queue (EAGAIN/ENOBUFS) is an error,
  /// counted in tx_errors, never a wait. Bus-off is left to the kernel (whose queue is then
  /// stopped, so sends fail): stats().bus_off only reports what the error frames said, since
  /// without CAN_ERR_RESTARTED in the error mask the restart would never be seen.
  std::error_code send(const can_frame& frame) override;
  CanBusStats stats() const override;
  std::string name() const override;
  std::string last_error() const override;

  /// True when a network interface of this name exists (whatever its type).
  static bool interface_exists(const std::string& interface);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// The BusEvent an error frame (can_id with CAN_ERR_FLAG) stands for: kBusOff for CAN_ERR_BUSOFF,
/// kRestarted for CAN_ERR_RESTARTED, otherwise kErrorFrame; detail names every error class set
/// and its data bytes, e.g. "controller: rx-passive tx-passive; tx/rx error counters 130/0".
BusEvent decode_error_frame(const can_frame& frame, api::Time t);

}  // namespace drive
