#pragma once
/// @file
/// A simulated CiA 402 drive node: NMT slave with heartbeat producer, SDO server over an object
/// dictionary, PDOs per the configured mapping, the CiA 402 state machine in profile velocity
/// (3) and cyclic synchronous velocity (9) modes, a first-order motor model with a current
/// limit and an i32 encoder, and fault injection for the master's error paths.
/// See docs/drive.md, "The simulated CiA 402 node (drive_sim)".

#include <linux/can.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "api/time.hpp"
#include "drive/can/can_bus.hpp"
#include "drive/protocol.hpp"

namespace drive::sim {

/// The motor behind the drive, seen at the motor shaft.
struct MotorModel {
  double time_constant_s = 0.030;          ///< first-order velocity response (default: 30 ms)
  double max_current_a = 10.0;             ///< current (torque) limit (default: 10 A)
  double torque_constant_nm_per_a = 0.05;  ///< kt (default: 0.05 Nm/A)
  double inertia_kgm2 = 2.5e-4;            ///< rotor + reflected load at the motor shaft
  double max_velocity_radps = 700.0;       ///< the demand is clamped to this (default: 700 rad/s)

  /// The acceleration the current limit allows: kt * I_max / J (rad/s^2; default 2000).
  double max_acceleration_radps2() const { return torque_constant_nm_per_a * max_current_a / inertia_kgm2; }
};

/// One node's configuration, given to its constructor.
struct Cia402NodeOptions {
  std::uint8_t node_id = 1;                         ///< 1..127
  double encoder_counts_per_rev = 4096.0;           ///< counts per motor shaft revolution
  double gear_ratio = 1.0;                          ///< motor revolutions per wheel revolution
  std::chrono::milliseconds heartbeat_period{100};  ///< default of 0x1017 (0 = no heartbeat)
  MotorModel motor;
  /// Position actual (0x6064) at construction; tests start near the i32 wrap.
  std::int32_t initial_position_counts = 0;
  /// After reset the PDOs hold the project layout (protocol.hpp) when true; otherwise the
  /// "factory" layout: RPDO1 = 0x6040, TPDO1 = 0x6041, PDO2s invalid and empty (default).
  bool project_pdo_defaults = false;
  std::string device_name = "robotd simulated CiA 402 drive";  ///< 0x1008
  Clock clock = steady_now;                        ///< every stamp and the model's time
  /// Advance the model on a background thread every 1 ms (default). When false nothing moves
  /// unless step_to() is called (deterministic tests with a manual clock).
  bool run_thread = true;

  /// Plant hook: called after each model step with the motor shaft velocity the drive's
  /// velocity loop produces (rad/s), e.g. to turn the simulator's wheel (divide by gear_ratio).
  /// Called without the node's lock held, on the stepping thread.
  std::function<void(double motor_velocity_radps)> on_velocity;
  /// Optional: the motor shaft angle (rad) of an external plant; when set, 0x6064 and 0x606C
  /// come from it instead of the internal model. Called without the node's lock held.
  std::function<double()> external_position_rad;
};

/// What the node received and what it did with it.
struct NodeCounters {
  std::uint64_t frames = 0;                 ///< every frame handed to handle_frame
  std::uint64_t not_for_us = 0;             ///< ids this node does not listen to
  std::uint64_t nmt_commands = 0;           ///< NMT commands executed
  std::uint64_t nmt_ignored = 0;            ///< malformed / unknown / other node / injected
  std::uint64_t sdo_requests = 0;
  std::uint64_t sdo_aborts_sent = 0;
  std::uint64_t sdo_ignored = 0;            ///< wrong DLC, or NMT stopped
  std::uint64_t syncs = 0;
  std::uint64_t rpdos = 0;                  ///< RPDOs processed
  std::uint64_t rpdos_short = 0;            ///< shorter than the mapping: ignored
  std::uint64_t rpdos_long = 0;             ///< longer than the mapping: first bytes used
  std::uint64_t rpdos_not_operational = 0;  ///< received outside NMT operational: ignored
  std::uint64_t rpdo_values_rejected = 0;   ///< a mapped value out of range (e.g. mode 42)
  std::uint64_t controlwords = 0;           ///< controlword writes (SDO or RPDO)
  std::uint64_t controlwords_ignored = 0;   ///< by the "ignore controlword" injection
  std::uint64_t tpdos_sent = 0;
  std::uint64_t heartbeats_sent = 0;
  std::uint64_t emcy_sent = 0;
  std::uint64_t send_errors = 0;
};

/// A snapshot of the node.
struct NodeStatus {
  protocol::NmtState nmt = protocol::NmtState::kBootUp;
  protocol::DriveState state = protocol::DriveState::kNotReadyToSwitchOn;
  std::uint16_t statusword = 0;
  std::uint16_t controlword = 0;
  std::int8_t mode = 0;                    ///< modes of operation display (0x6061)
  std::int32_t target_velocity = 0;        ///< counts/s (0x60FF)
  double demand_velocity_counts_s = 0.0;   ///< after the profile ramp
  std::int32_t velocity_actual = 0;        ///< counts/s (0x606C)
  std::int32_t position_actual = 0;        ///< counts (0x6064), wraps at 2^31
  double motor_velocity_radps = 0.0;
  double current_a = 0.0;                  ///< the model's current (|.| <= max_current_a)
  std::uint16_t error_code = 0;            ///< 0x603F
  api::Time model_time;                    ///< how far the model has been stepped
  NodeCounters counters;
};

class Cia402Node {
 public:
  /// How the node puts a frame on the bus (thread-safe, must not call back into the node).
  using SendFn = std::function<std::error_code(const can_frame&)>;

  /// Throws std::invalid_argument on a node id outside 1..127 or non-positive parameters.
  Cia402Node(Cia402NodeOptions options, SendFn send);
  ~Cia402Node();
  Cia402Node(const Cia402Node&) = delete;
  Cia402Node& operator=(const Cia402Node&) = delete;

  /// Powers up: boot-up heartbeat (0x700+id, 0x00), NMT pre-operational, drive in switch on
  /// disabled; starts the 1 kHz stepping thread when options.run_thread.
  void start();
  /// Stops the stepping thread; frames handed in afterwards are ignored.
  void stop();

  /// Every frame from the bus (any id; the node picks its own). Thread-safe.
  void handle_frame(const can_frame& frame, api::Time t_rx);
  /// Advances the model, the heartbeat and delayed PDOs on the 1 ms grid up to `t`.
  /// Never goes backwards. The stepping thread calls it with clock(); tests may call it.
  void step_to(api::Time t);

  NodeStatus status() const;
  const Cia402NodeOptions& options() const;

  // ---- fault injection ----
  /// Over-current: fault reaction active (quick stop ramp) then fault, 0x603F = 0x2310,
  /// EMCY 0x080+id. With `persistent` a fault reset re-trips at once until cleared.
  void inject_over_current(bool persistent = false);
  /// Clears a persistent over-current (a fault reset is still needed).
  void clear_over_current();
  /// The node keeps running but sends no heartbeats while paused.
  void set_heartbeat_paused(bool paused);
  /// TPDOs leave `delay` after the SYNC that triggered them (0 = at once).
  void set_tpdo_delay(std::chrono::milliseconds delay);
  /// "Answers in the wrong state": controlword writes are stored and acknowledged but the
  /// state machine does not move.
  void set_ignore_controlword(bool ignore);
  /// NMT commands are counted and ignored (the node stays where it is).
  void set_ignore_nmt(bool ignore);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Runs nodes on one bus endpoint: sets the endpoint's handlers to fan frames out to every
/// node, sends the nodes' frames on it. The bus must outlive the host.
class NodeHost {
 public:
  explicit NodeHost(CanBus& bus);
  ~NodeHost();
  NodeHost(const NodeHost&) = delete;
  NodeHost& operator=(const NodeHost&) = delete;

  /// Before start(). The node's send goes to the bus.
  Cia402Node& add(Cia402NodeOptions options);
  /// Sets the handlers, starts the bus, then the nodes (so the boot-ups are seen).
  std::error_code start();
  /// Stops the bus (no handler runs afterwards), then the nodes.
  void stop();
  std::vector<Cia402Node*> nodes() const;

 private:
  CanBus& bus_;
  std::vector<std::unique_ptr<Cia402Node>> nodes_;
  bool started_ = false;
};

}  // namespace drive::sim
