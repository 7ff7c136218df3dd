#pragma once
/// @file
/// The simulated robot in time: physics at 1 kHz, sensors at their own rates, slip events,
/// delivered through callbacks in time order. Camera frames are announced with their exact pose;
/// the caller renders them (sim_render) so that recording and live mode share this loop.

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "sim/diff_drive.hpp"
#include "sim/sensors.hpp"

namespace sim {

/// A wheel slip switched on over an interval of sim time (seconds from the start).
struct SlipEvent {
  double t_start_s = 0.0;
  double t_end_s = 0.0;
  WheelSlip slip;
};

/// The camera's mount on the body: optical axis forward, tilted down toward the floor.
struct CameraMount {
  double x_m = 0.18;         ///< forward of the body origin (m)
  double y_m = 0.0;          ///< left (m)
  double z_m = 0.55;         ///< above the floor (m)
  double tilt_down_deg = 33.0;  ///< optical axis below the horizontal (the paper: 33 or 42)
  /// T_body_camera of this mount (camera: z forward, x right, y down; body: x forward, z up).
  Eigen::Isometry3d T_body_camera() const;
};

struct WorldOptions {
  DiffDriveOptions robot;
  ImuModelOptions imu;
  EncoderModelOptions encoders;
  CameraMount camera;
  double camera_rate_hz = 30.0;          ///< frame rate (Hz)
  double ground_truth_rate_hz = 100.0;   ///< ground-truth pose rate (Hz)
  double physics_rate_hz = 1000.0;       ///< integration rate (Hz)
  /// IMU mount; the D435i's IMU sits near the camera, axes as the body's by default.
  Eigen::Isometry3d T_body_imu = Eigen::Translation3d(0.18, 0.0, 0.55) * Eigen::Isometry3d::Identity();
  /// Sensor clock offsets: each sensor's stamp = true time + offset (s).
  double imu_time_offset_s = 0.0;
  double camera_time_offset_s = 0.0;
  std::vector<SlipEvent> slip_events;
  /// Floor height (m) at a world point; default flat at z = 0. Ramps come from the scene.
  std::function<double(double x_m, double y_m)> floor_height_m;
  /// Friction coefficient of the floor at a world point; default 0.8 everywhere.
  std::function<double(double x_m, double y_m)> floor_friction;
  /// A wheel counts as slipping in the ground truth (slip.txt) when its contact speed and rim
  /// speed differ by more than this (m/s).
  double slip_report_threshold_mps = 0.05;
  api::Time start_time = api::Time::from_ns(1'000'000'000);  ///< stamp of sim time 0
  std::uint64_t seed = 1;
};

/// What the world reports, each in time order across kinds.
struct WorldCallbacks {
  std::function<void(const api::ImuSample&)> on_imu;
  std::function<void(const api::WheelSample&)> on_wheels;
  /// A camera frame is due: stamp and the true pose of the camera at that instant.
  std::function<void(api::Time, const Eigen::Isometry3d& T_world_camera)> on_camera;
  /// Ground truth of the body.
  std::function<void(api::Time, const Eigen::Isometry3d& T_world_body)> on_ground_truth;
};

class World {
 public:
  /// `controller(t_s, body)` returns (left, right) wheel rate commands in rad/s; it is called at
  /// 100 Hz. Without one, set_wheel_speeds() drives the robot.
  using Controller = std::function<Eigen::Vector2d(double t_s, const BodyState& body)>;

  World(const WorldOptions& options, double x_m, double y_m, double yaw_rad);
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  void set_callbacks(WorldCallbacks callbacks) { callbacks_ = std::move(callbacks); }
  void set_controller(Controller controller) { controller_ = std::move(controller); }
  void set_wheel_speeds(double left_radps, double right_radps);

  /// Runs the world up to sim time t_s (seconds since start), firing callbacks on the way.
  void advance_to(double t_s);

  double time_s() const { return static_cast<double>(step_) / options_.physics_rate_hz; }
  api::Time stamp(double t_s) const { return options_.start_time + t_s; }
  const DiffDriveRobot& robot() const { return robot_; }
  Eigen::Isometry3d T_world_body() const;
  /// The calibration a dataset of this world carries (camera intrinsics are the renderer's).
  api::Calibration calibration(const api::CameraIntrinsics& intrinsics) const;
  /// Ground-truth slip intervals so far, as slip.txt lists them: the forced events and the
  /// intervals in which a wheel lost traction on the floor.
  std::vector<api::SlipInterval> slip_intervals() const;
  const WorldOptions& options() const { return options_; }

 private:
  void emit_due(double t_s);
  WheelSlip slip_at(double t_s) const;
  void update_pose_3d();
  void track_traction_slip(double t_s);

  WorldOptions options_;
  DiffDriveRobot robot_;
  ImuModel imu_;
  EncoderModel encoders_;
  WorldCallbacks callbacks_;
  Controller controller_;
  std::int64_t step_ = 0;
  // The body's pose in 3D (on the floor surface) and the IMU's motion, by finite differences.
  Eigen::Isometry3d T_world_body_ = Eigen::Isometry3d::Identity();
  Eigen::Vector3d p_imu_prev_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_imu_prev_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_world_imu_prev_ = Eigen::Matrix3d::Identity();
  // Sums over the current IMU interval (IMU frame): angle increments and specific force * dt.
  Eigen::Vector3d imu_angle_sum_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d imu_force_sum_ = Eigen::Vector3d::Zero();
  double imu_sum_dt_ = 0.0;
  // Traction slips seen so far, per wheel: open interval start or -1.
  std::vector<api::SlipInterval> traction_slips_;
  double slip_open_left_ = -1.0, slip_open_right_ = -1.0;
  std::int64_t next_imu_ = 0, next_wheels_ = 0, next_camera_ = 0, next_gt_ = 0, next_control_ = 0;
};

/// A pose on the floor as a 3D transform.
Eigen::Isometry3d planar_pose(double x_m, double y_m, double yaw_rad);

}  // namespace sim
