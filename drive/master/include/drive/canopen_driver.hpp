#pragma once
/// @file
/// The CANopen CiA 402 WheelDriver. Callers use drive::WheelDriver and make_canopen_driver();
/// this header is for tests and tools that step the SYNC cycle themselves (tick()) or need the
/// master (drive_cli's SDO reads).

#include <array>
#include <mutex>

#include "drive/canopen_master.hpp"
#include "drive/wheel_driver.hpp"

namespace drive {

class CanopenDriver final : public WheelDriver {
 public:
  /// Throws std::invalid_argument on a bad configuration (node ids, layout, kinematics).
  CanopenDriver(CanBus& bus, DriverConfig config);
  ~CanopenDriver() override;

  std::string start() override;
  void stop() override;
  CommandResult command(double v_mps, double omega_radps) override;
  void estop() override;
  std::string release() override;
  void reset_faults() override;
  DriverState state() const override;
  void set_encoder_callback(EncoderCallback callback) override;

  /// One SYNC cycle at config.clock(): heartbeat check, SYNC, watchdog, limits, RPDOs. The SYNC
  /// thread calls it each period; with sync_thread = false the owner does.
  void tick();
  canopen::Master& master() { return master_; }
  const DiffDriveKinematics& kinematics() const { return kinematics_; }

 private:
  void on_node_event(std::uint8_t node, canopen::Master::NodeEvent event, const canopen::NodeStatus& status);
  void on_emcy(std::uint8_t node, std::uint16_t code, std::uint8_t reg, api::Time t);
  bool on_pdo(const can_frame& frame, api::Time t);
  void on_bus_event(const BusEvent& event);
  std::string configure_node(std::uint8_t node, int axis);
  std::string bring_up_node(std::uint8_t node);

  // Under mutex_:
  void trip(StopReason reason, std::string detail);
  void advance_limiters(api::Time now);
  void send_rpdos(bool include_controlword);
  bool stopped() const { return stop_reason_ != StopReason::kNone; }
  void log(const std::string& line) const;

  DriverConfig config_;
  DiffDriveKinematics kinematics_;
  canopen::PdoCodec codec_;
  canopen::Master master_;
  std::array<std::uint8_t, 2> node_{};

  mutable std::mutex mutex_;
  std::array<Cia402Axis, 2> axis_;
  std::array<RateLimiter, 2> limiter_;
  std::array<EncoderAccumulator, 2> encoder_;
  std::array<WheelState, 2> wheel_{};
  std::array<bool, 2> was_enabled_{};
  std::array<std::uint64_t, 2> position_sync_{};  // SYNC count at the last position actual
  std::array<std::uint16_t, 2> controlword_{};
  std::uint64_t sync_count_ = 0;
  std::uint64_t published_sync_ = 0;
  api::Time last_sync_;
  api::Time last_limiter_;
  bool limiter_started_ = false;
  api::Time last_command_;
  api::Time running_since_;
  bool started_ = false;
  bool running_ = false;   // NMT started, PDOs flowing
  bool estop_latched_ = false;
  bool watchdog_tripped_ = false;
  StopReason stop_reason_ = StopReason::kNotStarted;
  std::string stop_detail_;
  BodyVelocity commanded_;
  DriverCounters counters_;
  EncoderCallback on_encoder_;
};

}  // namespace drive
