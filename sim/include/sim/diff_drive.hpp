#pragma once
/// @file
/// The simulated differential-drive robot: two driven wheels and a passive caster on the floor
/// (z up). Wheel speeds are the input; each wheel follows its command within an acceleration
/// limit. What moves the body is each wheel's ground contact speed, which differs from its
/// rotation (what the encoder sees) in two ways: a slip ratio forced by a scenario event, and the
/// traction limit of the floor: the contact speed cannot change faster than mu * g, so a wheel
/// accelerated harder than that on a low-friction floor ("snowy road") spins, and one braked
/// harder skids.

#include <Eigen/Core>

namespace sim {

/// The paper's platform: body 0.46 x 0.48 x 0.61 m, 25 kg.
struct DiffDriveOptions {
  double wheel_radius_m = 0.0825;          ///< wheel radius (m)
  double track_width_m = 0.40;             ///< distance between wheel contact points (m)
  /// |wheel rate| limit (rad/s): 2.06 m/s at the rim, what hub-motor delivery robots reach and
  /// enough for the real wheeled-robot runs in shared/data (OpenLORIS, up to ~1.4 m/s + turns).
  double max_wheel_speed_radps = 25.0;
  double max_wheel_accel_radps2 = 40.0;    ///< |wheel angular acceleration| limit (rad/s^2), 3.3 m/s^2
  double body_length_m = 0.46;             ///< footprint along x (m)
  double body_width_m = 0.48;              ///< footprint along y (m)
  double body_height_m = 0.61;             ///< height (m)
  double mass_kg = 25.0;                   ///< mass (kg)
};

/// Slip ratio s per wheel: ground contact speed = (1 - s) * radius * wheel rate.
/// s > 0: the wheel spins faster than the ground moves (low friction); s < 0: it skids, the
/// ground moving faster than the wheel turns (pushed); s = 1: spinning in place.
struct WheelSlip {
  double left = 0.0;
  double right = 0.0;
  bool any() const { return left != 0.0 || right != 0.0; }
};

/// Kinematic and inertial state of the body, in the world frame unless named otherwise.
struct BodyState {
  double x_m = 0.0, y_m = 0.0, yaw_rad = 0.0;  ///< planar pose of the body origin
  double v_mps = 0.0;                          ///< forward speed (body x)
  double omega_radps = 0.0;                    ///< yaw rate
  double accel_mps2 = 0.0;                     ///< d v / dt over the last step
  double alpha_radps2 = 0.0;                   ///< d omega / dt over the last step
  double step_v_mps = 0.0;      ///< mean forward speed over the last step (what moved the body)
  double step_omega_radps = 0.0;  ///< mean yaw rate over the last step
};

class DiffDriveRobot {
 public:
  explicit DiffDriveRobot(const DiffDriveOptions& options);

  /// Places the robot at rest at a planar pose.
  void reset(double x_m, double y_m, double yaw_rad);
  /// Commanded wheel rates (rad/s); clamped to the speed limit.
  void set_wheel_speeds(double left_radps, double right_radps);
  /// A forced slip ratio per wheel (scenario events); zero lets the friction model decide.
  void set_slip(const WheelSlip& slip) { slip_ = slip; }
  /// Friction coefficient under each wheel (default 0.8: dry indoor floor).
  void set_friction(double mu_left, double mu_right);
  /// Horizontal fraction of the distance driven along the surface (cos of the pitch on a ramp).
  void set_ground_scale(double scale) { ground_scale_ = scale; }
  /// Advances by dt seconds (use small steps, ~1 ms): wheel rates, contact speeds, exact arc.
  void step(double dt_s);

  const BodyState& body() const { return body_; }
  double left_angle_rad() const { return left_angle_; }
  double right_angle_rad() const { return right_angle_; }
  double left_rate_radps() const { return left_rate_; }
  double right_rate_radps() const { return right_rate_; }
  const WheelSlip& slip() const { return slip_; }
  /// Ground contact speed of each wheel (m/s).
  double left_contact_mps() const { return left_contact_; }
  double right_contact_mps() const { return right_contact_; }
  /// |contact speed - rim speed| of the worse wheel (m/s): how much the wheels slip right now.
  double slip_speed_left_mps() const;
  double slip_speed_right_mps() const;
  const DiffDriveOptions& options() const { return options_; }

  /// Wheel rates (rad/s) that give body speed v and yaw rate omega without slip.
  Eigen::Vector2d wheel_rates_for(double v_mps, double omega_radps) const;

 private:
  DiffDriveOptions options_;
  BodyState body_;
  WheelSlip slip_;
  double left_cmd_ = 0.0, right_cmd_ = 0.0;
  double left_rate_ = 0.0, right_rate_ = 0.0;
  double left_angle_ = 0.0, right_angle_ = 0.0;
  double left_contact_ = 0.0, right_contact_ = 0.0;
  double mu_left_ = 0.8, mu_right_ = 0.8;
  double ground_scale_ = 1.0;
};

}  // namespace sim
