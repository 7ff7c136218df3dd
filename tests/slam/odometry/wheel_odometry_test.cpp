// WheelOdometry's gyro buffer stays bounded whatever the streams do.

#include <gtest/gtest.h>

#include "slam/odometry/wheel_odometry.hpp"

namespace {

using slam::odometry::WheelOdometry;
using slam::odometry::WheelOdometryOptions;

api::ImuSample gyro_at(double t_s, double yaw_rate) {
  api::ImuSample s;
  s.t = api::Time::from_ns(static_cast<std::int64_t>(t_s * 1e9));
  s.gyro_radps = Eigen::Vector3d(0.0, 0.0, yaw_rate);
  return s;
}

api::WheelSample wheels_at(double t_s, double angle) {
  return api::WheelSample{api::Time::from_ns(static_cast<std::int64_t>(t_s * 1e9)), angle, angle};
}

TEST(WheelOdometry, GyroSamplesAreConsumedWhileDriving) {
  WheelOdometry odo(WheelOdometryOptions{});
  for (int k = 0; k < 6000; ++k) {  // 30 s: gyro at 200 Hz, wheels at 100 Hz, driving straight
    odo.push(gyro_at(1.0 + k * 0.005, 0.0));
    if (k % 2 == 1) odo.push(wheels_at(1.0 + k * 0.005, k * 0.01));
  }
  EXPECT_LE(odo.pending_gyro_samples(), 3u);
}

TEST(WheelOdometry, AGyroStreamThatLagsTheWheelsDoesNotPileUp) {
  // The gyro's stamps trail the wheels' by 2 s (a world running behind the wall clock): it can
  // never cover a wheel interval, so the wheels' yaw is used, and the buffer must stay bounded.
  WheelOdometry odo(WheelOdometryOptions{});
  for (int k = 0; k < 24000; ++k) {  // 120 s
    odo.push(gyro_at(1.0 + k * 0.005, 0.0));
    if (k % 2 == 1) odo.push(wheels_at(3.0 + k * 0.005, k * 0.01));
  }
  EXPECT_LE(odo.pending_gyro_samples(), 2000u);
  // ... and a gyro that runs ahead of the wheels is trimmed to what the next interval needs.
  WheelOdometry ahead(WheelOdometryOptions{});
  for (int k = 0; k < 24000; ++k) {
    ahead.push(gyro_at(3.0 + k * 0.005, 0.0));
    if (k % 2 == 1) ahead.push(wheels_at(1.0 + k * 0.005, 0.0));  // standing still
  }
  EXPECT_LE(ahead.pending_gyro_samples(), 2000u);
}

}  // namespace
