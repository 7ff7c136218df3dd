#include "sim/sensors.hpp"

#include <cmath>
#include <stdexcept>

namespace sim {

ImuModel::ImuModel(const ImuModelOptions& options, std::uint64_t seed)
    : options_(options),
      rng_(seed),
      gyro_bias_(options.initial_gyro_bias_radps),
      accel_bias_(options.initial_accel_bias_mps2) {
  if (!(options.rate_hz > 0.0)) throw std::invalid_argument("imu: rate must be > 0");
}

Eigen::Vector3d ImuModel::noise3(double sigma) {
  const double x = rng_.gaussian(sigma), y = rng_.gaussian(sigma), z = rng_.gaussian(sigma);
  return Eigen::Vector3d(x, y, z);
}

api::ImuSample ImuModel::sample(api::Time t, const Eigen::Vector3d& omega_imu_radps,
                                const Eigen::Vector3d& specific_force_imu_mps2) {
  api::ImuSample s;
  s.t = t;
  if (!options_.noise_enabled) {
    s.gyro_radps = omega_imu_radps + gyro_bias_;
    s.accel_mps2 = specific_force_imu_mps2 + accel_bias_;
    return s;
  }
  const double dt = 1.0 / options_.rate_hz;
  const double sqrt_rate = std::sqrt(options_.rate_hz);
  const auto& n = options_.noise;
  gyro_bias_ += noise3(n.gyro_random_walk * std::sqrt(dt));
  accel_bias_ += noise3(n.accel_random_walk * std::sqrt(dt));
  s.gyro_radps = omega_imu_radps + gyro_bias_ + noise3(n.gyro_noise_density * sqrt_rate);
  s.accel_mps2 = specific_force_imu_mps2 + accel_bias_ + noise3(n.accel_noise_density * sqrt_rate);
  return s;
}

EncoderModel::EncoderModel(const EncoderModelOptions& options) : options_(options) {
  if (!(options.counts_per_rev > 0.0) || !(options.rate_hz > 0.0)) {
    throw std::invalid_argument("encoder: counts per revolution and rate must be > 0");
  }
}

std::int64_t EncoderModel::counts(double angle_rad) const {
  return static_cast<std::int64_t>(std::floor(angle_rad / (2.0 * M_PI) * options_.counts_per_rev));
}

double EncoderModel::angle(std::int64_t counts) const {
  return static_cast<double>(counts) * 2.0 * M_PI / options_.counts_per_rev;
}

api::WheelSample EncoderModel::sample(api::Time t, double left_rad, double right_rad) const {
  return api::WheelSample{t, angle(counts(left_rad)), angle(counts(right_rad))};
}

}  // namespace sim
