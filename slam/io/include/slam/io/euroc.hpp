#pragma once
/// @file
/// The EuRoC MAV / ASL dataset layout: mav0/cam0/{data.csv, data/, sensor.yaml},
/// mav0/imu0/{data.csv, sensor.yaml}, optional mav0/cam1 and ground truth. Stamps are integer
/// nanoseconds; the body frame is the IMU's (imu0's T_BS is the identity).

#include <Eigen/Geometry>
#include <filesystem>

#include "api/calibration.hpp"

namespace slam::io {

/// One camera's sensor.yaml.
struct EurocCamera {
  api::CameraIntrinsics intrinsics;  ///< from intrinsics [fu fv cu cv], resolution, distortion
  Eigen::Isometry3d T_body_camera = Eigen::Isometry3d::Identity();  ///< T_BS
  double rate_hz = 0.0;  ///< frame rate (Hz), 0 when the file has none
};

/// The IMU's sensor.yaml.
struct EurocImu {
  Eigen::Isometry3d T_body_imu = Eigen::Isometry3d::Identity();  ///< T_BS
  api::ImuNoise noise;  ///< gyroscope_/accelerometer_ noise_density and random_walk
  double rate_hz = 0.0;
};

/// Reads a camera sensor.yaml (OpenCV FileStorage; the files start with %YAML:1.0). Only the
/// pinhole model with radial-tangential (or no) distortion is taken. Throws DatasetError naming
/// the file and key for a missing or malformed entry or a T_BS whose rotation is not orthonormal.
EurocCamera read_euroc_camera_yaml(const std::filesystem::path& path);

/// Reads the IMU sensor.yaml; noise figures absent from the file keep api::ImuNoise's defaults.
EurocImu read_euroc_imu_yaml(const std::filesystem::path& path);

/// The calibration of an EuRoC sequence from mav0/cam0/sensor.yaml and mav0/imu0/sensor.yaml:
/// camera intrinsics, T_body_camera = cam0's T_BS, T_body_imu = imu0's T_BS, IMU noise; the
/// wheel and depth fields keep their defaults (EuRoC has neither), and so do T_body_imu and the
/// IMU noise when there is no imu0/sensor.yaml. `mav0` is the mav0 folder.
api::Calibration read_euroc_calibration(const std::filesystem::path& mav0);

}  // namespace slam::io
