#include "sim/sensors.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace sim {
namespace {

TEST(RandomTest, SameSeedSameSequenceAndUnitGaussian) {
  Random a(5), b(5), c(6);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(a.next_u64(), b.next_u64());
  EXPECT_NE(Random(5).next_u64(), c.next_u64());
  Random g(11);
  double sum = 0, sum2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = g.gaussian();
    sum += x;
    sum2 += x * x;
  }
  EXPECT_NEAR(sum / n, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(sum2 / n, 1.0, 0.02);
}

TEST(ImuModelTest, WhiteNoiseHasTheDatasheetDensity) {
  ImuModelOptions o;
  o.noise.gyro_random_walk = 1e-12;  // isolate the white noise
  o.noise.accel_random_walk = 1e-12;
  ImuModel imu(o, 3);
  const int n = 40000;
  double g2 = 0, a2 = 0;
  for (int i = 0; i < n; ++i) {
    const auto s = imu.sample(api::Time::from_ns(i * 5'000'000LL), Eigen::Vector3d::Zero(),
                              Eigen::Vector3d::Zero());
    g2 += (s.gyro_radps - o.initial_gyro_bias_radps).squaredNorm();
    a2 += (s.accel_mps2 - o.initial_accel_bias_mps2).squaredNorm();
  }
  const double gyro_sigma = o.noise.gyro_noise_density * std::sqrt(o.rate_hz);
  const double accel_sigma = o.noise.accel_noise_density * std::sqrt(o.rate_hz);
  EXPECT_NEAR(std::sqrt(g2 / (3 * n)), gyro_sigma, 0.02 * gyro_sigma);
  EXPECT_NEAR(std::sqrt(a2 / (3 * n)), accel_sigma, 0.02 * accel_sigma);
}

TEST(ImuModelTest, BiasWalksWithTheRandomWalkDensity) {
  ImuModelOptions o;
  const int runs = 200, n = 2000;  // 10 s each
  double var = 0;
  for (int r = 0; r < runs; ++r) {
    ImuModel imu(o, 100 + r);
    for (int i = 0; i < n; ++i) imu.sample(api::Time::from_ns(i), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
    var += (imu.gyro_bias() - o.initial_gyro_bias_radps).squaredNorm() / 3.0;
  }
  const double expected = o.noise.gyro_random_walk * std::sqrt(n / o.rate_hz);  // sigma after 10 s
  EXPECT_NEAR(std::sqrt(var / runs), expected, 0.15 * expected);
}

TEST(EncoderModelTest, ZeroNoiseEncodersGiveTheWheelAngleToOneCount) {
  EncoderModel enc({100.0, 4096.0});
  const double count = 2.0 * M_PI / 4096.0;
  for (double a : {0.0, 0.001, 1.0, -2.5, 123.456}) {
    const auto s = enc.sample(api::Time{}, a, -a);
    EXPECT_LE(s.left_rad, a + 1e-12);
    EXPECT_GT(s.left_rad, a - count);
    EXPECT_LE(s.right_rad, -a + 1e-12);
    EXPECT_GT(s.right_rad, -a - count);
  }
  EXPECT_EQ(enc.counts(2.0 * M_PI), 4096);
  EXPECT_DOUBLE_EQ(enc.angle(4096), 2.0 * M_PI);
}

}  // namespace
}  // namespace sim
