#include "sim/world.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "slam/odometry/wheel_odometry.hpp"

namespace sim {
namespace {

// A controller that drives a gentle S-curve: speed 0.6 m/s, yaw rate switching sign every 4 s.
World::Controller s_curve(const DiffDriveRobot& kinematics) {
  return [&kinematics](double t, const BodyState&) {
    const double omega = (static_cast<int>(t / 4.0) % 2 == 0 ? 0.4 : -0.4);
    return kinematics.wheel_rates_for(t < 1.0 ? 0.0 : 0.6, t < 1.0 ? 0.0 : omega);
  };
}

struct Recorded {
  std::vector<api::ImuSample> imu;
  std::vector<api::WheelSample> wheels;
  std::vector<std::pair<api::Time, Eigen::Isometry3d>> gt, camera;
};

Recorded run(WorldOptions options, double duration) {
  World world(options, 0, 0, 0);
  DiffDriveRobot kinematics(options.robot);
  Recorded rec;
  world.set_callbacks({[&](const api::ImuSample& s) { rec.imu.push_back(s); },
                       [&](const api::WheelSample& s) { rec.wheels.push_back(s); },
                       [&](api::Time t, const Eigen::Isometry3d& T) { rec.camera.emplace_back(t, T); },
                       [&](api::Time t, const Eigen::Isometry3d& T) { rec.gt.emplace_back(t, T); }});
  world.set_controller(s_curve(kinematics));
  world.advance_to(duration);
  return rec;
}

double yaw_of(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

// Strapdown integration of planar IMU samples (IMU axes = body axes), from rest at the origin.
struct Integrated {
  double yaw = 0, x = 0, y = 0, vx = 0, vy = 0;
};
// Integrates the samples stamped up to `until`.
Integrated integrate(const std::vector<api::ImuSample>& imu, const Eigen::Vector3d& gyro_bias,
                     const Eigen::Vector3d& accel_bias, double gravity, api::Time until) {
  Integrated s;
  for (std::size_t k = 1; k < imu.size() && imu[k].t <= until; ++k) {
    const double dt = api::seconds_between(imu[k].t, imu[k - 1].t);
    const Eigen::Vector3d w = imu[k].gyro_radps - gyro_bias;
    const Eigen::Vector3d f = imu[k].accel_mps2 - accel_bias;
    const double yaw_mid = s.yaw + 0.5 * w.z() * dt;
    const double ax = std::cos(yaw_mid) * f.x() - std::sin(yaw_mid) * f.y();
    const double ay = std::sin(yaw_mid) * f.x() + std::cos(yaw_mid) * f.y();
    s.x += s.vx * dt + 0.5 * ax * dt * dt;
    s.y += s.vy * dt + 0.5 * ay * dt * dt;
    s.vx += ax * dt;
    s.vy += ay * dt;
    s.yaw += w.z() * dt;
    EXPECT_NEAR(f.z(), gravity, 1.0);
  }
  return s;
}

WorldOptions body_imu_options() {
  WorldOptions o;
  o.T_body_imu = Eigen::Isometry3d::Identity();  // IMU at the body origin: no lever arm
  return o;
}

TEST(WorldTest, IdealImuIntegratesToTheTrueMotion) {
  WorldOptions o = body_imu_options();
  o.imu.noise_enabled = false;
  const Recorded rec = run(o, 20.0);
  const Integrated s = integrate(rec.imu, o.imu.initial_gyro_bias_radps, o.imu.initial_accel_bias_mps2,
                                 o.imu.gravity_mps2, rec.gt.back().first);
  const Eigen::Isometry3d& T = rec.gt.back().second;
  EXPECT_NEAR(std::remainder(s.yaw - yaw_of(T), 2 * M_PI), 0.0, 1e-6);
  EXPECT_NEAR(s.x, T.translation().x(), 0.01);
  EXPECT_NEAR(s.y, T.translation().y(), 0.01);
}

TEST(WorldTest, NoisyImuIntegratesToTheTrueMotionWithinItsNoiseBounds) {
  WorldOptions o = body_imu_options();
  const double duration = 20.0;
  const Recorded rec = run(o, duration);
  const Integrated s = integrate(rec.imu, o.imu.initial_gyro_bias_radps, o.imu.initial_accel_bias_mps2,
                                 o.imu.gravity_mps2, rec.gt.back().first);
  const Eigen::Isometry3d& T = rec.gt.back().second;
  // Yaw error: white noise (angle random walk) + bias random walk, 4 sigma.
  const auto& n = o.imu.noise;
  const double yaw_sigma = n.gyro_noise_density * std::sqrt(duration) +
                           n.gyro_random_walk * std::pow(duration, 1.5) / std::sqrt(3.0);
  EXPECT_LT(std::abs(std::remainder(s.yaw - yaw_of(T), 2 * M_PI)), 4 * yaw_sigma);
  EXPECT_GT(std::abs(std::remainder(s.yaw - yaw_of(T), 2 * M_PI)), 0.0);  // the noise is there
}

TEST(WorldTest, SamplesArriveAtTheirRatesInTimeOrder) {
  const Recorded rec = run(WorldOptions{}, 10.0);
  EXPECT_NEAR(static_cast<double>(rec.imu.size()), 2000, 2);
  EXPECT_NEAR(static_cast<double>(rec.wheels.size()), 1000, 2);
  EXPECT_NEAR(static_cast<double>(rec.camera.size()), 300, 2);
  for (std::size_t k = 1; k < rec.imu.size(); ++k) EXPECT_LT(rec.imu[k - 1].t, rec.imu[k].t);
}

TEST(WorldTest, CameraPoseIsBodyPoseTimesTheTiltedMount) {
  const Recorded rec = run(WorldOptions{}, 3.0);
  const Eigen::Isometry3d T_bc = CameraMount{}.T_body_camera();
  // The optical axis points forward and 33 degrees down.
  const Eigen::Vector3d z = T_bc.linear().col(2);
  EXPECT_NEAR(std::asin(-z.z()) * 180 / M_PI, 33.0, 1e-9);
  EXPECT_NEAR(T_bc.linear().determinant(), 1.0, 1e-12);
  // Camera frames coincide in time with ground-truth samples every 10 ms only approximately;
  // at t = 0 both are at the start pose.
  EXPECT_TRUE(rec.camera.front().second.isApprox(rec.gt.front().second * T_bc));
}

TEST(WorldTest, SameSeedSameSamplesDifferentSeedDifferentNoise) {
  WorldOptions a;
  a.seed = 7;
  const Recorded r1 = run(a, 5.0), r2 = run(a, 5.0);
  ASSERT_EQ(r1.imu.size(), r2.imu.size());
  for (std::size_t k = 0; k < r1.imu.size(); ++k) {
    EXPECT_EQ(r1.imu[k].gyro_radps, r2.imu[k].gyro_radps);
    EXPECT_EQ(r1.imu[k].accel_mps2, r2.imu[k].accel_mps2);
  }
  a.seed = 8;
  const Recorded r3 = run(a, 5.0);
  EXPECT_NE(r1.imu[100].gyro_radps, r3.imu[100].gyro_radps);
}

TEST(WorldTest, SlipShowsAsEncoderGyroDisagreementOnlyDuringTheEvent) {
  WorldOptions o = body_imu_options();
  o.imu.noise_enabled = false;
  o.imu.initial_gyro_bias_radps.setZero();
  o.slip_events.push_back({5.0, 6.0, WheelSlip{0.6, 0.0}});  // left wheel spins
  const Recorded rec = run(o, 8.0);
  // Encoder yaw rate vs gyro yaw rate, per wheel interval.
  double worst_in = 0, worst_out = 0;
  std::size_t imu_k = 0;
  for (std::size_t k = 1; k < rec.wheels.size(); ++k) {
    const auto tw = slam::odometry::wheel_twist(rec.wheels[k - 1], rec.wheels[k], o.robot.wheel_radius_m,
                                                o.robot.track_width_m);
    while (imu_k + 1 < rec.imu.size() && rec.imu[imu_k].t < rec.wheels[k].t) ++imu_k;
    const double diff = std::abs(tw.omega_radps - rec.imu[imu_k].gyro_radps.z());
    const double t = api::seconds_between(rec.wheels[k].t, o.start_time);
    if (t > 5.1 && t < 5.9) worst_in = std::max(worst_in, diff);
    if ((t > 2.0 && t < 4.9) || t > 6.2) worst_out = std::max(worst_out, diff);
  }
  EXPECT_GT(worst_in, 0.5);    // the slipping wheel turns 60% more than the ground moves
  EXPECT_LT(worst_out, 0.12);  // outside: only encoder quantization and the S-curve switches
  World world(o, 0, 0, 0);
  world.advance_to(8.0);
  const auto intervals = world.slip_intervals();
  ASSERT_EQ(intervals.size(), 1u);  // the event, its grip-regaining tail merged into it
  EXPECT_EQ(intervals[0].wheel, api::SlipInterval::Wheel::kLeft);
  EXPECT_EQ(intervals[0].t_start, o.start_time + 5.0);
}

TEST(WorldTest, OnARampTheBodyClimbsAndTheImuSeesTheSlope) {
  WorldOptions o = body_imu_options();
  o.imu.noise_enabled = false;
  o.imu.initial_gyro_bias_radps.setZero();
  o.imu.initial_accel_bias_mps2.setZero();
  // A 10% ramp from x = 2 m to x = 12 m, flat before and after (smoothed edges).
  o.floor_height_m = [](double x, double) { return 0.1 * std::clamp(x - 2.0, 0.0, 10.0); };
  World world(o, 0, 0, 0);
  DiffDriveRobot kinematics(o.robot);
  world.set_controller([&](double, const BodyState&) { return kinematics.wheel_rates_for(0.5, 0.0); });
  std::vector<api::ImuSample> imu;
  world.set_callbacks({[&](const api::ImuSample& s) { imu.push_back(s); }, nullptr, nullptr, nullptr});
  world.advance_to(14.0);  // well onto the ramp
  const Eigen::Isometry3d T = world.T_world_body();
  const double x = T.translation().x();
  ASSERT_GT(x, 3.0);
  ASSERT_LT(x, 11.0);
  EXPECT_NEAR(T.translation().z(), 0.1 * (x - 2.0), 1e-9);
  const double pitch = std::atan(0.1);
  EXPECT_NEAR(std::asin(T.linear()(2, 0)), pitch, 1e-6);  // body x points up the slope
  // At constant speed on the slope the accelerometer reads gravity tilted by the pitch.
  const Eigen::Vector3d f = imu.back().accel_mps2;
  EXPECT_NEAR(f.x(), 9.81 * std::sin(pitch), 1e-3);
  EXPECT_NEAR(f.z(), 9.81 * std::cos(pitch), 1e-3);
  // The wheels roll along the surface: driven distance = surface distance.
  const double surface = (x - 2.0) / std::cos(pitch) + 2.0;
  EXPECT_NEAR(world.robot().left_angle_rad() * o.robot.wheel_radius_m, surface, 0.02);
}

TEST(WorldTest, HardAccelerationOnALowFrictionFloorSpinsTheWheels) {
  WorldOptions o = body_imu_options();
  o.imu.noise_enabled = false;
  o.floor_friction = [](double x, double) { return x > 1.0 ? 0.05 : 0.8; };  // ice after 1 m
  World world(o, 0, 0, 0);
  DiffDriveRobot kinematics(o.robot);
  world.set_controller([&](double t, const BodyState&) {
    return kinematics.wheel_rates_for(t < 4.0 ? 0.3 : 1.2, 0.0);  // floor it at t = 4 s, on ice
  });
  world.advance_to(8.0);
  const auto slips = world.slip_intervals();
  ASSERT_FALSE(slips.empty());
  EXPECT_GE(api::seconds_between(slips.front().t_start, o.start_time), 4.0);
  EXPECT_LT(api::seconds_between(slips.front().t_start, o.start_time), 4.1);
  // Rim speed ran ahead of the ground: the encoders overstate the distance.
  const double rim = world.robot().left_angle_rad() * o.robot.wheel_radius_m;
  EXPECT_GT(rim, world.T_world_body().translation().x() + 0.05);
}

TEST(WorldTest, IdealImuWithALeverArmIntegratesToTheImuMotion) {
  WorldOptions o;  // default mount: IMU 0.18 m forward, 0.55 m up
  o.imu.noise_enabled = false;
  const Recorded rec = run(o, 12.0);
  const Integrated s = integrate(rec.imu, o.imu.initial_gyro_bias_radps, o.imu.initial_accel_bias_mps2,
                                 o.imu.gravity_mps2, rec.gt.back().first);
  const Eigen::Isometry3d T_start = rec.gt.front().second * o.T_body_imu;
  const Eigen::Isometry3d T_end = rec.gt.back().second * o.T_body_imu;
  const Eigen::Vector3d moved = T_end.translation() - T_start.translation();
  EXPECT_NEAR(s.x, moved.x(), 0.01);
  EXPECT_NEAR(s.y, moved.y(), 0.01);
}

TEST(WheelOdometryTest, FollowsTheTrueMotionAndTheGyroResistsSlip) {
  WorldOptions o = body_imu_options();
  o.slip_events.push_back({6.0, 7.5, WheelSlip{0.5, 0.0}});
  World world(o, 0, 0, 0);
  DiffDriveRobot kinematics(o.robot);
  auto opts = slam::odometry::WheelOdometryOptions::from_calibration(world.calibration({}));
  slam::odometry::WheelOdometry with_gyro(opts);
  opts.use_gyro = false;
  slam::odometry::WheelOdometry wheels_only(opts);
  world.set_callbacks({[&](const api::ImuSample& s) { with_gyro.push(s); },
                       [&](const api::WheelSample& s) {
                         with_gyro.push(s);
                         wheels_only.push(s);
                       },
                       nullptr, nullptr});
  world.set_controller(s_curve(kinematics));
  world.advance_to(15.0);
  const double true_yaw = world.robot().body().yaw_rad;
  const auto yaw = [](const api::StampedPose& p) { return 2 * std::atan2(p.q_xyzw[2], p.q_xyzw[3]); };
  const double err_gyro = std::abs(std::remainder(yaw(with_gyro.trajectory().back()) - true_yaw, 2 * M_PI));
  const double err_wheels = std::abs(std::remainder(yaw(wheels_only.trajectory().back()) - true_yaw, 2 * M_PI));
  EXPECT_LT(err_gyro, 0.02);
  EXPECT_GT(err_wheels, 5 * err_gyro);
  // The bias was learnt during the first second at rest.
  EXPECT_NEAR(with_gyro.gyro_bias_radps(), o.imu.initial_gyro_bias_radps.z(), 5e-4);
}

TEST(WheelOdometryTest, WithoutKeepingTheTrajectoryOnlyTheLatestPoseIsHeldAndItIsTheSame) {
  WorldOptions o = body_imu_options();
  World world(o, 0, 0, 0);
  DiffDriveRobot kinematics(o.robot);
  auto opts = slam::odometry::WheelOdometryOptions::from_calibration(world.calibration({}));
  slam::odometry::WheelOdometry all(opts);
  opts.keep_trajectory = false;
  slam::odometry::WheelOdometry latest(opts);
  world.set_callbacks({[&](const api::ImuSample& s) {
                         all.push(s);
                         latest.push(s);
                       },
                       [&](const api::WheelSample& s) {
                         all.push(s);
                         latest.push(s);
                       },
                       nullptr, nullptr});
  world.set_controller(s_curve(kinematics));
  world.advance_to(6.0);
  EXPECT_GT(all.trajectory().size(), 500u);
  ASSERT_EQ(latest.trajectory().size(), 1u);
  EXPECT_EQ(latest.trajectory().back().t, all.trajectory().back().t);
  EXPECT_TRUE(latest.trajectory().back().p.isApprox(all.trajectory().back().p));
}

}  // namespace
}  // namespace sim
