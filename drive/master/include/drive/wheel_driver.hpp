#pragma once
/// @file
/// drive::WheelDriver: the daemon's one seam to the wheels (../shared/design.md, "Key seams").
/// command(v, omega), estop(), release(), the state of each wheel, and an encoder callback that
/// produces api::WheelSample. The CANopen implementation comes from make_canopen_driver().

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "api/samples.hpp"
#include "drive/can/can_bus.hpp"
#include "drive/cia402_axis.hpp"
#include "drive/kinematics.hpp"
#include "drive/pdo_layout.hpp"
#include "drive/protocol.hpp"

namespace drive {

/// Why the wheels are held stopped. Every reason but kNone and kWatchdog latches until release().
enum class StopReason : std::uint8_t {
  kNone,           ///< driving
  kNotStarted,     ///< start() not called or not finished
  kStartupFailed,  ///< start() failed (stop_detail says where)
  kEstop,          ///< estop() called
  kHeartbeatLost,  ///< a node's heartbeat stopped within the consumer time
  kNodeRebooted,   ///< a node sent a boot-up while running (it reset itself)
  kDriveFault,     ///< a drive went to fault (EMCY / statusword)
  kDriveDisabled,  ///< a drive left operation enabled on its own
  kBusOff,         ///< the CAN controller went bus-off
  kBusError,       ///< a frame could not be sent
  kStatusStale,    ///< no statusword from a drive for too long
  kNodeNotOperational,  ///< a node left NMT operational (heartbeat shows another state)
  kStopped,        ///< stop() called
};
const char* to_string(StopReason reason);

/// The state of one wheel.
struct WheelState {
  std::uint8_t node_id = 0;
  protocol::NmtState nmt = protocol::NmtState::kBootUp;
  bool node_lost = false;
  AxisState axis;                 ///< CiA 402 state, statusword, error code, last update
  double command_radps = 0.0;     ///< requested wheel speed after clamping (rad/s)
  double target_radps = 0.0;      ///< the limited speed sent to the drive (rad/s)
  double actual_radps = 0.0;      ///< velocity actual (rad/s)
  double angle_rad = 0.0;         ///< accumulated wheel angle (rad)
  std::int32_t position_raw = 0;  ///< last position actual value (counts)
  std::uint64_t emcy = 0;         ///< EMCY messages received
};

struct DriverCounters {
  std::uint64_t commands = 0;
  std::uint64_t commands_clamped = 0;   ///< finite but beyond a limit: clamped
  std::uint64_t commands_rejected = 0;  ///< NaN/inf or absurdly large: rejected, zero commanded
  std::uint64_t commands_refused = 0;   ///< while stopped (estop latched, fault, not started)
  std::uint64_t cycles = 0;             ///< SYNC cycles run
  std::uint64_t rpdo_send_errors = 0;
  std::uint64_t tpdos = 0;
  std::uint64_t short_pdos = 0;         ///< TPDOs shorter than the layout: ignored
  std::uint64_t unknown_frames = 0;     ///< from the master: ids nobody claimed
  std::uint64_t watchdog_trips = 0;
  std::uint64_t heartbeat_losses = 0;
  std::uint64_t faults = 0;
  std::uint64_t encoder_samples = 0;
};

/// A snapshot of the driver.
struct DriverState {
  bool started = false;
  bool enabled = false;           ///< both drives in operation enabled and no stop reason
  bool estop_latched = false;
  bool watchdog_tripped = false;  ///< no command within the watchdog time: ramping to zero
  StopReason stop_reason = StopReason::kNotStarted;
  std::string stop_detail;        ///< "node 2 heartbeat lost", "node 1 fault 0x2310 ..."
  std::array<WheelState, 2> wheels{};  ///< 0: left, 1: right
  BodyVelocity commanded;         ///< last accepted command after clamping
  BodyVelocity actual;            ///< from the velocity actual values
  api::Time last_sync;
  DriverCounters counters;
};

/// What command() did with a request.
enum class CommandResult : std::uint8_t { kAccepted, kClamped, kRejected, kRefused };

class WheelDriver {
 public:
  using EncoderCallback = std::function<void(const api::WheelSample& sample)>;

  virtual ~WheelDriver() = default;
  WheelDriver() = default;
  WheelDriver(const WheelDriver&) = delete;
  WheelDriver& operator=(const WheelDriver&) = delete;

  /// Brings the drives up (see docs/drive.md). Returns an empty string on success, the reason
  /// otherwise (the wheels then stay stopped with kStartupFailed).
  virtual std::string start() = 0;
  /// Stops the wheels (quick stop, zero target), stops SYNC and the bus.
  virtual void stop() = 0;
  /// Body velocity command: forward speed (m/s), yaw rate (rad/s). Feeds the watchdog.
  virtual CommandResult command(double v_mps, double omega_radps) = 0;
  /// Quick stop on both drives; latched until release().
  virtual void estop() = 0;
  /// Clears a latched stop once its cause is gone and re-enables the drives. Returns an empty
  /// string on success, why not otherwise (the latch then stays).
  virtual std::string release() = 0;
  /// Asks faulted drives for a fault reset (bounded retries); release() afterwards to drive.
  virtual void reset_faults() = 0;
  virtual DriverState state() const = 0;
  /// Called with each odometry sample (stamped with its SYNC time) on the bus thread.
  virtual void set_encoder_callback(EncoderCallback callback) = 0;
};

/// Everything make_canopen_driver needs.
struct DriverConfig {
  std::uint8_t left_node = 1;   ///< CANopen node id of the left drive
  std::uint8_t right_node = 2;  ///< CANopen node id of the right drive
  canopen::PdoLayout pdo_layout = canopen::PdoLayout::standard();
  DiffDriveConfig kinematics;
  AxisLimits limits;            ///< per axis, at the wheel
  Cia402Config cia402;          ///< mode of operation, fault reset retries
  std::chrono::nanoseconds sync_period = std::chrono::milliseconds(10);  ///< (default: 10 ms)
  std::chrono::milliseconds command_timeout{500};   ///< watchdog (default: 0.5 s)
  std::chrono::milliseconds heartbeat_producer_time{100};  ///< written to 0x1017 (default: 100 ms)
  std::chrono::milliseconds heartbeat_consumer_time{300};  ///< node lost after (default: 300 ms)
  std::chrono::milliseconds status_timeout{200};   ///< no TPDO1 for this long while enabled -> stop
  std::chrono::milliseconds sdo_timeout{200};
  std::chrono::milliseconds boot_timeout{2000};    ///< wait for a boot-up/heartbeat (real time)
  std::chrono::milliseconds enable_timeout{2000};  ///< wait for operation enabled (SYNC thread only)
  /// Write profile acceleration/deceleration (0x6083/0x6084) and quick stop deceleration
  /// (0x6085) from the limits at start-up (default: true).
  bool write_profile_parameters = true;
  /// Commands beyond this multiple of a limit are taken for garbage and rejected (default: 10).
  double reject_factor = 10.0;
  /// Send RPDO2 at once on command() (the drive applies synchronous RPDOs at the next SYNC);
  /// otherwise only on SYNC (default: true).
  bool send_on_command = true;
  /// Run the SYNC producer thread (default: true). False: the owner calls
  /// CanopenDriver::tick() once per period (tests, with an injected clock).
  bool sync_thread = true;
  Clock clock = steady_now;  ///< the daemon's time base: watchdog, heartbeats, sample stamps
  /// Where the driver writes its log lines (stops, faults, bad input); default: stderr.
  std::function<void(const std::string& line)> log;
};

/// The CANopen CiA 402 implementation over `bus` (which must outlive it). Throws
/// std::invalid_argument on a bad configuration.
std::unique_ptr<WheelDriver> make_canopen_driver(CanBus& bus, const DriverConfig& config);

}  // namespace drive
