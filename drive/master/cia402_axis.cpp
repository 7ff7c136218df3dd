#include "drive/cia402_axis.hpp"

namespace drive {

using protocol::DriveState;
namespace cw = protocol::controlword;

const char* to_string(DriveState state) {
  switch (state) {
    case DriveState::kNotReadyToSwitchOn: return "not ready to switch on";
    case DriveState::kSwitchOnDisabled: return "switch on disabled";
    case DriveState::kReadyToSwitchOn: return "ready to switch on";
    case DriveState::kSwitchedOn: return "switched on";
    case DriveState::kOperationEnabled: return "operation enabled";
    case DriveState::kQuickStopActive: return "quick stop active";
    case DriveState::kFaultReactionActive: return "fault reaction active";
    case DriveState::kFault: return "fault";
  }
  return "?";
}

Cia402Axis::Cia402Axis(Cia402Config config) : config_(config) {}

void Cia402Axis::on_statusword(std::uint16_t statusword, std::int8_t mode_display, api::Time t) {
  state_.statusword = statusword;
  state_.mode_display = mode_display;
  state_.state = protocol::decode_statusword(statusword);
  state_.last_update = t;
  state_.seen = true;
  if (!faulted() && reset_requested_) {  // the reset worked
    reset_requested_ = false;
    reset_phase_ = 0;
    state_.fault_reset_exhausted = false;
    state_.error_code = 0;
  }
}

void Cia402Axis::on_error_code(std::uint16_t code) { state_.error_code = code; }

void Cia402Axis::request_fault_reset() {
  reset_requested_ = true;
  reset_phase_ = 0;
  reset_wait_ = 0;
  state_.fault_resets = 0;
  state_.fault_reset_exhausted = false;
}

std::uint16_t Cia402Axis::next_controlword() {
  const DriveState s = state_.state;
  if (s == DriveState::kFault) {
    if (!reset_requested_ || state_.fault_reset_exhausted) return cw::kDisableVoltage;
    if (reset_phase_ == 0) {  // bit 7 low for one cycle, then the rising edge
      if (state_.fault_resets >= config_.max_fault_resets) {
        state_.fault_reset_exhausted = true;
        reset_requested_ = false;
        return cw::kDisableVoltage;
      }
      reset_phase_ = 1;
      return cw::kDisableVoltage;
    }
    if (reset_phase_ == 1) {
      ++state_.fault_resets;
      reset_phase_ = 2;
      reset_wait_ = 0;
      return cw::kFaultReset;
    }
    // Hold bit 7 high while waiting for the drive to leave the fault state.
    if (++reset_wait_ >= config_.fault_reset_wait_cycles) reset_phase_ = 0;
    return cw::kFaultReset;
  }
  if (s == DriveState::kFaultReactionActive || s == DriveState::kNotReadyToSwitchOn) return cw::kDisableVoltage;

  const std::uint16_t halt = halt_ ? cw::kHalt : 0;
  switch (goal_) {
    case Goal::kQuickStop:
      if (s == DriveState::kSwitchOnDisabled) return cw::kDisableVoltage;
      return cw::kQuickStop;
    case Goal::kDisabled:
      if (s == DriveState::kSwitchOnDisabled || s == DriveState::kQuickStopActive) return cw::kDisableVoltage;
      return cw::kShutdown;
    case Goal::kEnabled:
      switch (s) {
        case DriveState::kSwitchOnDisabled: return cw::kShutdown;
        case DriveState::kReadyToSwitchOn: return cw::kSwitchOn;
        case DriveState::kSwitchedOn: return static_cast<std::uint16_t>(cw::kEnableOperation | halt);
        case DriveState::kOperationEnabled: return static_cast<std::uint16_t>(cw::kEnableOperation | halt);
        // Leave quick stop through switch-on-disabled (transition 12), then walk up again.
        case DriveState::kQuickStopActive: return cw::kDisableVoltage;
        default: return cw::kDisableVoltage;
      }
  }
  return cw::kDisableVoltage;
}

}  // namespace drive
