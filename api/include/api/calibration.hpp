#pragma once
/// @file
/// Sensor calibration of a robot or dataset (calibration.json); see docs/dataset-format.md.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

namespace api {

/// Pinhole intrinsics with radial-tangential (plumb bob) distortion, as OpenCV and TUM define it.
struct CameraIntrinsics {
  int width = 640;           ///< image width (px)
  int height = 480;          ///< image height (px)
  double fx = 525.0;         ///< focal length x (px)
  double fy = 525.0;         ///< focal length y (px)
  double cx = 319.5;         ///< principal point x (px)
  double cy = 239.5;         ///< principal point y (px)
  /// k1, k2, p1, p2, k3 (k3 optional: 4 or 5 values, or empty for none)
  std::vector<double> distortion;
};

/// Noise figures of the IMU, continuous time (as in Kalibr / EuRoC sensor.yaml).
struct ImuNoise {
  double gyro_noise_density = 1.7e-4;   ///< rad/s/sqrt(Hz)
  double gyro_random_walk = 2.0e-5;     ///< rad/s^2/sqrt(Hz)
  double accel_noise_density = 2.0e-3;  ///< m/s^2/sqrt(Hz)
  double accel_random_walk = 3.0e-3;    ///< m/s^3/sqrt(Hz)
};

/// Everything the engine needs to know about the sensors' geometry and noise.
struct Calibration {
  CameraIntrinsics camera;
  double depth_scale = 5000.0;  ///< depth PNG units per metre
  Eigen::Isometry3d T_body_camera = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_body_imu = Eigen::Isometry3d::Identity();
  double wheel_radius_m = 0.0825;  ///< wheel radius (m)
  double track_width_m = 0.40;     ///< distance between the wheel contact points (m)
  /// Encoder counts per wheel revolution; set when wheels.txt holds ticks instead of radians.
  std::optional<double> encoder_ticks_per_rev;
  double wheel_speed_noise_radps = 0.01;  ///< encoder angular-rate noise (rad/s)
  ImuNoise imu;
  double camera_imu_time_offset_s = 0.0;  ///< t_imu = t_camera + offset (s)
};

}  // namespace api
