#pragma once
/// @file
/// Sensor models of the simulated robot: an IMU with white noise and bias random walk, and
/// quantized wheel encoders. Each takes the true quantity and returns what the sensor reports.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "sim/random.hpp"

namespace sim {

/// A BMI055-class IMU (the D435i's): figures from its datasheet, continuous-time densities.
struct ImuModelOptions {
  double rate_hz = 200.0;             ///< sample rate (Hz)
  api::ImuNoise noise{2.4e-4, 2.0e-5, 1.5e-3, 4.0e-4};  ///< densities; see api::ImuNoise
  Eigen::Vector3d initial_gyro_bias_radps = Eigen::Vector3d(0.002, -0.001, 0.0015);
  Eigen::Vector3d initial_accel_bias_mps2 = Eigen::Vector3d(0.02, -0.015, 0.03);
  bool noise_enabled = true;          ///< false: ideal IMU (biases stay at their initial values)
  double gravity_mps2 = 9.81;         ///< magnitude of gravity (m/s^2), world -z
};

class ImuModel {
 public:
  ImuModel(const ImuModelOptions& options, std::uint64_t seed);

  /// One reading from the true angular rate and specific force, both in the IMU frame.
  /// The discrete white-noise sigma is density * sqrt(rate); the bias walks by
  /// random_walk * sqrt(1 / rate) per sample.
  api::ImuSample sample(api::Time t, const Eigen::Vector3d& omega_imu_radps,
                        const Eigen::Vector3d& specific_force_imu_mps2);

  const Eigen::Vector3d& gyro_bias() const { return gyro_bias_; }
  const Eigen::Vector3d& accel_bias() const { return accel_bias_; }
  const ImuModelOptions& options() const { return options_; }

 private:
  Eigen::Vector3d noise3(double sigma);

  ImuModelOptions options_;
  Random rng_;
  Eigen::Vector3d gyro_bias_;
  Eigen::Vector3d accel_bias_;
};

/// Incremental wheel encoders: the reported angle is the true wheel angle quantized to whole
/// counts (floor), like a counter read at the sample instant.
struct EncoderModelOptions {
  double rate_hz = 100.0;           ///< sample rate (Hz)
  double counts_per_rev = 4096.0;   ///< counts per wheel revolution (after gearing and x4)
};

class EncoderModel {
 public:
  explicit EncoderModel(const EncoderModelOptions& options);
  /// Counts for a true wheel angle (rad).
  std::int64_t counts(double angle_rad) const;
  /// The angle (rad) those counts stand for.
  double angle(std::int64_t counts) const;
  /// A wheel sample as the encoder reports it.
  api::WheelSample sample(api::Time t, double left_rad, double right_rad) const;
  const EncoderModelOptions& options() const { return options_; }

 private:
  EncoderModelOptions options_;
};

}  // namespace sim
