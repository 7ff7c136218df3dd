#pragma once
/// @file
/// Differential-drive kinematics, per-axis limits with a jerk-limited rate limiter, and encoder
/// odometry with 32-bit wrap-around. Pure functions and small value types: no bus, no threads.

#include <cstdint>

namespace drive {

/// The geometry and gearing of the base. The daemon fills it from api::Calibration (wheel radius,
/// track width, encoder resolution) and its own configuration (gear ratio, polarity).
struct DiffDriveConfig {
  double wheel_radius_m = 0.0825;  ///< wheel radius (m)
  double track_width_m = 0.40;     ///< distance between the wheel contact points (m)
  double gear_ratio = 1.0;         ///< motor revolutions per wheel revolution
  double counts_per_motor_rev = 4096.0;  ///< encoder counts per motor revolution (0x6064 units)
  /// +1 or -1: a positive motor velocity turns the wheel forward (+1) or backward (-1, the
  /// mirrored motor of most bases).
  int left_polarity = 1;
  int right_polarity = 1;
};

/// Wheel angular velocities (rad/s at the wheel, positive drives forward).
struct WheelSpeeds {
  double left_radps = 0.0;
  double right_radps = 0.0;
};

/// Body velocity: forward speed (m/s) and yaw rate (rad/s, counter-clockwise positive).
struct BodyVelocity {
  double v_mps = 0.0;
  double omega_radps = 0.0;
};

class DiffDriveKinematics {
 public:
  /// Throws std::invalid_argument on non-positive radius, track, gear ratio or resolution, or a
  /// polarity other than +-1.
  explicit DiffDriveKinematics(DiffDriveConfig config);

  WheelSpeeds to_wheels(BodyVelocity body) const;
  BodyVelocity to_body(WheelSpeeds wheels) const;

  /// Wheel rad/s -> motor counts/s (0x60FF / 0x606C units), polarity applied. 0: left, 1: right.
  double wheel_to_counts_per_s(int axis, double wheel_radps) const;
  double counts_per_s_to_wheel(int axis, double counts_per_s) const;
  /// Encoder counts -> wheel angle (rad), polarity applied.
  double counts_to_wheel_rad(int axis, double counts) const;

  const DiffDriveConfig& config() const { return config_; }

 private:
  DiffDriveConfig config_;
  double counts_per_wheel_rad_;
};

/// Limits of one axis, at the wheel.
struct AxisLimits {
  double max_velocity_radps = 20.0;    ///< |wheel speed| (rad/s) (default: 20)
  double max_accel_radps2 = 20.0;      ///< speeding up (rad/s^2) (default: 20)
  double max_decel_radps2 = 40.0;      ///< slowing down, also the watchdog ramp (rad/s^2) (default: 40)
  double max_jerk_radps3 = 200.0;      ///< |d accel / dt| (rad/s^3); 0 = no jerk limit (default: 200)
};

/// A jerk-limited acceleration profile toward a target speed: each step the acceleration moves
/// toward the most it may have at most max_jerk * dt, and it is brought back to zero in time to
/// arrive at the target without overshoot.
class RateLimiter {
 public:
  explicit RateLimiter(AxisLimits limits = {});
  /// Advances by dt seconds toward `target` (clamped to the velocity limit); returns the speed.
  double step(double target, double dt);
  /// Jumps to `velocity` with zero acceleration (start-up, quick stop taken by the drive).
  void reset(double velocity = 0.0);
  double velocity() const { return v_; }
  double acceleration() const { return a_; }
  const AxisLimits& limits() const { return limits_; }

 private:
  AxisLimits limits_;
  double v_ = 0.0;
  double a_ = 0.0;
};

/// Accumulates a 32-bit position actual value into an unbounded count, across wrap-around
/// (the difference of two readings is taken modulo 2^32, so a step of less than 2^31 counts
/// between readings is always right).
class EncoderAccumulator {
 public:
  /// Returns the accumulated counts since the first reading (which is 0).
  std::int64_t update(std::int32_t raw);
  std::int64_t counts() const { return total_; }
  bool started() const { return started_; }
  void reset() { started_ = false; total_ = 0; }

 private:
  bool started_ = false;
  std::int32_t last_ = 0;
  std::int64_t total_ = 0;
};

}  // namespace drive
