#pragma once
/// @file
/// The CiA 402 device state machine of one axis, seen from the master: it decodes the statusword
/// and chooses the next controlword toward a goal (enabled, disabled, quick stop), with a bounded
/// fault reset (rising edge of bit 7). Pure logic: no bus, no threads, no clock of its own.

#include <cstdint>
#include <string>

#include "api/time.hpp"
#include "drive/protocol.hpp"

namespace drive {

const char* to_string(protocol::DriveState state);

struct Cia402Config {
  std::int8_t mode = protocol::kModeProfileVelocity;  ///< 0x6060: 3 profile velocity (default), 9 CSV
  int max_fault_resets = 3;   ///< fault reset attempts before giving up (default: 3)
  int fault_reset_wait_cycles = 10;  ///< cycles to wait for the fault to clear after an edge (default: 10)
};

/// What the master knows about one axis.
struct AxisState {
  protocol::DriveState state = protocol::DriveState::kNotReadyToSwitchOn;
  std::uint16_t statusword = 0;
  std::int8_t mode_display = 0;
  std::uint16_t error_code = 0;   ///< last from EMCY or 0x603F (0 = none)
  api::Time last_update;          ///< time of the last statusword
  bool seen = false;              ///< a statusword has arrived
  int fault_resets = 0;           ///< attempts in the current reset request
  bool fault_reset_exhausted = false;  ///< all attempts made, still in fault
};

class Cia402Axis {
 public:
  enum class Goal : std::uint8_t { kDisabled, kEnabled, kQuickStop };

  explicit Cia402Axis(Cia402Config config = {});

  void on_statusword(std::uint16_t statusword, std::int8_t mode_display, api::Time t);
  void on_error_code(std::uint16_t code);

  void set_goal(Goal goal) { goal_ = goal; }
  Goal goal() const { return goal_; }
  void set_halt(bool halt) { halt_ = halt; }
  void set_mode(std::int8_t mode) { config_.mode = mode; }
  std::int8_t mode() const { return config_.mode; }
  /// Starts a fault reset: up to max_fault_resets rising edges of bit 7.
  void request_fault_reset();

  /// The controlword for this cycle (call once per cycle: the reset edge spans cycles).
  std::uint16_t next_controlword();

  const AxisState& state() const { return state_; }
  bool enabled() const { return state_.state == protocol::DriveState::kOperationEnabled; }
  bool faulted() const {
    return state_.state == protocol::DriveState::kFault || state_.state == protocol::DriveState::kFaultReactionActive;
  }

 private:
  Cia402Config config_;
  AxisState state_;
  Goal goal_ = Goal::kDisabled;
  bool halt_ = false;
  bool reset_requested_ = false;
  int reset_phase_ = 0;  // 0: bit 7 low, 1: bit 7 high (edge sent), then waiting
  int reset_wait_ = 0;
};

}  // namespace drive
