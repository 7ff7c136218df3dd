#pragma once
/// @file
/// The CANopen (CiA 301) and CiA 402 constants shared by the master (robot::drive) and the
/// simulated drive node (robot::drive_sim): COB-IDs, object indices, SDO command specifiers and
/// abort codes, controlword commands and statusword states, and the PDO layout. Header only.

#include <cstdint>

namespace drive::protocol {

// ---- COB-IDs (predefined connection set, 11-bit identifiers) ----
inline constexpr std::uint32_t kNmt = 0x000;            ///< NMT command: [cs, node] (node 0 = all)
inline constexpr std::uint32_t kSync = 0x080;           ///< SYNC (no data, or a 1-byte counter)
inline constexpr std::uint32_t kEmcyBase = 0x080;       ///< + node id: emergency
inline constexpr std::uint32_t kTpdo1Base = 0x180;      ///< + node id: node -> master
inline constexpr std::uint32_t kRpdo1Base = 0x200;      ///< + node id: master -> node
inline constexpr std::uint32_t kTpdo2Base = 0x280;
inline constexpr std::uint32_t kRpdo2Base = 0x300;
inline constexpr std::uint32_t kSdoTxBase = 0x580;      ///< + node id: SDO server -> client
inline constexpr std::uint32_t kSdoRxBase = 0x600;      ///< + node id: SDO client -> server
inline constexpr std::uint32_t kHeartbeatBase = 0x700;  ///< + node id: NMT state byte

// ---- NMT ----
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};
/// NMT state as the heartbeat reports it.
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};

// ---- SDO (CiA 301 7.2.4.3): first byte of every SDO frame ----
inline constexpr std::uint8_t kSdoCcsDownloadInitiate = 0x20;  ///< client: write, ccs = 1
inline constexpr std::uint8_t kSdoCcsDownloadSegment = 0x00;   ///< client: write segment, ccs = 0
inline constexpr std::uint8_t kSdoCcsUploadInitiate = 0x40;    ///< client: read, ccs = 2
inline constexpr std::uint8_t kSdoCcsUploadSegment = 0x60;     ///< client: read segment, ccs = 3
inline constexpr std::uint8_t kSdoScsUploadSegment = 0x00;     ///< server: segment, scs = 0
inline constexpr std::uint8_t kSdoScsDownloadSegment = 0x20;   ///< server: segment ack, scs = 1
inline constexpr std::uint8_t kSdoScsUploadInitiate = 0x40;    ///< server: read response, scs = 2
inline constexpr std::uint8_t kSdoScsDownloadInitiate = 0x60;  ///< server: write ack, scs = 3
inline constexpr std::uint8_t kSdoAbort = 0x80;                ///< either side: abort, cs = 4

/// SDO abort codes (CiA 301 table 22) the project uses.
enum class SdoAbort : std::uint32_t {
  kToggleBit = 0x05030000,
  kTimeout = 0x05040000,
  kUnknownCommand = 0x05040001,
  kUnsupportedAccess = 0x06010000,
  kWriteOnly = 0x06010001,
  kReadOnly = 0x06010002,
  kNoObject = 0x06020000,
  kCannotMapToPdo = 0x06040041,
  kPdoTooLong = 0x06040042,
  kGeneralIncompatibility = 0x06040043,
  kHardwareError = 0x06060000,
  kLengthMismatch = 0x06070010,
  kLengthTooHigh = 0x06070012,
  kLengthTooLow = 0x06070013,
  kNoSubindex = 0x06090011,
  kValueRange = 0x06090030,
  kValueTooHigh = 0x06090031,
  kValueTooLow = 0x06090032,
  kGeneralError = 0x08000000,
  kCannotStore = 0x08000020,
  kWrongDeviceState = 0x08000022,
};

// ---- Object dictionary entries used ----
inline constexpr std::uint16_t kErrorRegister = 0x1001;
inline constexpr std::uint16_t kConsumerHeartbeatTime = 0x1016;
inline constexpr std::uint16_t kProducerHeartbeatTime = 0x1017;  ///< u16, ms
inline constexpr std::uint16_t kRpdoCommunicationBase = 0x1400;  ///< + pdo number - 1
inline constexpr std::uint16_t kRpdoMappingBase = 0x1600;
inline constexpr std::uint16_t kTpdoCommunicationBase = 0x1800;
inline constexpr std::uint16_t kTpdoMappingBase = 0x1A00;
inline constexpr std::uint16_t kErrorCode = 0x603F;          ///< u16, CiA 402 error code
inline constexpr std::uint16_t kControlword = 0x6040;        ///< u16
inline constexpr std::uint16_t kStatusword = 0x6041;         ///< u16
inline constexpr std::uint16_t kModesOfOperation = 0x6060;   ///< i8
inline constexpr std::uint16_t kModesDisplay = 0x6061;       ///< i8
inline constexpr std::uint16_t kPositionActual = 0x6064;     ///< i32, encoder counts
inline constexpr std::uint16_t kVelocityActual = 0x606C;     ///< i32, counts/s
inline constexpr std::uint16_t kProfileAcceleration = 0x6083;  ///< u32, counts/s^2
inline constexpr std::uint16_t kProfileDeceleration = 0x6084;  ///< u32, counts/s^2
inline constexpr std::uint16_t kQuickStopDeceleration = 0x6085;  ///< u32, counts/s^2
inline constexpr std::uint16_t kTargetVelocity = 0x60FF;     ///< i32, counts/s

/// A mapping entry of 0x16xx / 0x1Axx: index << 16 | subindex << 8 | bit length.
constexpr std::uint32_t mapping_entry(std::uint16_t index, std::uint8_t subindex, std::uint8_t bits) {
  return (static_cast<std::uint32_t>(index) << 16) | (static_cast<std::uint32_t>(subindex) << 8) | bits;
}

/// PDO transmission type 1: on every SYNC.
inline constexpr std::uint8_t kTransmissionEverySync = 1;
/// Bit 31 of a PDO COB-ID entry (sub 1 of 0x14xx/0x18xx): PDO not valid.
inline constexpr std::uint32_t kPdoInvalid = 0x80000000u;

// ---- CiA 402 ----
/// Controlword commands (bits 0-3 and 7).
namespace controlword {
inline constexpr std::uint16_t kShutdown = 0x0006;
inline constexpr std::uint16_t kSwitchOn = 0x0007;
inline constexpr std::uint16_t kDisableVoltage = 0x0000;
inline constexpr std::uint16_t kQuickStop = 0x0002;
inline constexpr std::uint16_t kDisableOperation = 0x0007;
inline constexpr std::uint16_t kEnableOperation = 0x000F;
inline constexpr std::uint16_t kFaultReset = 0x0080;  ///< rising edge of bit 7
inline constexpr std::uint16_t kHalt = 0x0100;         ///< bit 8
}  // namespace controlword

/// Drive states, decoded from the statusword.
enum class DriveState : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
};

/// Statusword -> state (CiA 402 table 30: mask 0x4F for the first two, 0x6F for the rest).
constexpr DriveState decode_statusword(std::uint16_t sw) {
  if ((sw & 0x4F) == 0x00) return DriveState::kNotReadyToSwitchOn;
  if ((sw & 0x4F) == 0x40) return DriveState::kSwitchOnDisabled;
  if ((sw & 0x6F) == 0x21) return DriveState::kReadyToSwitchOn;
  if ((sw & 0x6F) == 0x23) return DriveState::kSwitchedOn;
  if ((sw & 0x6F) == 0x27) return DriveState::kOperationEnabled;
  if ((sw & 0x6F) == 0x07) return DriveState::kQuickStopActive;
  if ((sw & 0x4F) == 0x0F) return DriveState::kFaultReactionActive;
  if ((sw & 0x4F) == 0x08) return DriveState::kFault;
  return DriveState::kNotReadyToSwitchOn;
}

/// A statusword that encodes `state` (bits 0-6; the node adds bits such as target reached).
constexpr std::uint16_t encode_statusword(DriveState state) {
  switch (state) {
    case DriveState::kNotReadyToSwitchOn: return 0x0000;
    case DriveState::kSwitchOnDisabled: return 0x0040;
    case DriveState::kReadyToSwitchOn: return 0x0021;
    case DriveState::kSwitchedOn: return 0x0023;
    case DriveState::kOperationEnabled: return 0x0027;
    case DriveState::kQuickStopActive: return 0x0007;
    case DriveState::kFaultReactionActive: return 0x000F;
    case DriveState::kFault: return 0x0008;
  }
  return 0x0000;
}

/// Statusword bits beyond the state.
inline constexpr std::uint16_t kStatusVoltageEnabled = 0x0010;
inline constexpr std::uint16_t kStatusWarning = 0x0080;
inline constexpr std::uint16_t kStatusRemote = 0x0200;
inline constexpr std::uint16_t kStatusTargetReached = 0x0400;

/// Modes of operation (0x6060).
inline constexpr std::int8_t kModeProfileVelocity = 3;
inline constexpr std::int8_t kModeCyclicSyncVelocity = 9;

/// The PDO layout this project configures at start-up (issue 5), per drive node:
/// RPDO1 = controlword (u16) + modes of operation (i8), RPDO2 = target velocity (i32),
/// TPDO1 = statusword (u16) + modes display (i8), TPDO2 = position actual (i32) + velocity
/// actual (i32); TPDOs on every SYNC.
inline constexpr std::uint8_t kRpdo1Length = 3;
inline constexpr std::uint8_t kRpdo2Length = 4;
inline constexpr std::uint8_t kTpdo1Length = 3;
inline constexpr std::uint8_t kTpdo2Length = 8;

/// CiA 402 error codes (0x603F) the simulated node raises.
inline constexpr std::uint16_t kErrorOverCurrent = 0x2310;
inline constexpr std::uint16_t kErrorHeartbeat = 0x8130;  ///< life guard / heartbeat error

}  // namespace drive::protocol
