#include "slam/odometry/encoder_twist.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "slam/odometry/wheel_odometry.hpp"

namespace slam::odometry {
namespace {

constexpr double kR = 0.0825;
constexpr double kB = 0.40;

api::WheelSample wheels(double t_s, double left, double right) {
  return {api::Time::from_ns(static_cast<std::int64_t>(std::llround(t_s * 1e9))), left, right};
}

EncoderTwistOptions options_with(const Eigen::Isometry3d& T_body_imu) {
  EncoderTwistOptions o;
  o.wheel_radius_m = kR;
  o.track_width_m = kB;
  o.T_body_imu = T_body_imu;
  return o;
}

TEST(EncoderTwist, StraightDriveGivesForwardSpeedAndNoYawRate) {
  const EncoderTwist tw =
      encoder_twist(wheels(1.0, 0.0, 0.0), wheels(1.01, 0.1, 0.1), options_with(Eigen::Isometry3d::Identity()));
  EXPECT_EQ(tw.status, EncoderStatus::kOk);
  EXPECT_NEAR(tw.left_rate_radps, 10.0, 1e-9);
  EXPECT_NEAR(tw.v_mps, kR * 10.0, 1e-9);
  EXPECT_NEAR(tw.omega_radps, 0.0, 1e-12);
  EXPECT_TRUE(tw.v_imu_mps.isApprox(Eigen::Vector3d(kR * 10.0, 0, 0), 1e-9));
}

TEST(EncoderTwist, TurnInPlaceMovesAnOffsetImuSideways) {
  // IMU 0.18 m ahead of the axle: a pure yaw rate moves it along +y (left) at omega * 0.18.
  Eigen::Isometry3d T_body_imu = Eigen::Isometry3d::Identity();
  T_body_imu.translation() = Eigen::Vector3d(0.18, 0.0, 0.55);
  const EncoderTwist tw =
      encoder_twist(wheels(1.0, 0.0, 0.0), wheels(1.01, -0.05, 0.05), options_with(T_body_imu));
  const double omega = kR * 10.0 / kB;
  EXPECT_NEAR(tw.v_mps, 0.0, 1e-12);
  EXPECT_NEAR(tw.omega_radps, omega, 1e-9);
  EXPECT_TRUE(tw.v_imu_mps.isApprox(Eigen::Vector3d(0.0, 0.18 * omega, 0.0), 1e-9));
  EXPECT_TRUE(tw.omega_imu_radps.isApprox(Eigen::Vector3d(0, 0, omega), 1e-9));
}

TEST(EncoderTwist, ImuVelocityMatchesNumericDerivativeOfTheImuPose) {
  // A rotated and offset IMU on an arc: the IMU origin's velocity in the IMU frame must equal the
  // finite difference of its world position, rotated into the IMU frame.
  Eigen::Isometry3d T_body_imu = Eigen::Isometry3d::Identity();
  T_body_imu.linear() = (Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()) *
                         Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitX()) *
                         Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()))
                            .toRotationMatrix();
  T_body_imu.translation() = Eigen::Vector3d(0.12, -0.07, 0.4);
  const double wl = 6.0, wr = 9.0, dt = 0.01;
  const EncoderTwist tw = encoder_twist(wheels(2.0, 1.0, 2.0),
                                        wheels(2.0 + dt, 1.0 + wl * dt, 2.0 + wr * dt),
                                        options_with(T_body_imu));
  const double v = kR * (wl + wr) / 2, w = kR * (wr - wl) / kB;
  auto T_world_imu = [&](double t) {  // body on the arc from the origin, heading 0 at t = 0
    const double yaw = w * t;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() = Eigen::Vector3d(v / w * std::sin(yaw), v / w * (1 - std::cos(yaw)), 0);
    return T * T_body_imu;
  };
  const double h = 1e-6;
  const Eigen::Vector3d v_world =
      (T_world_imu(h).translation() - T_world_imu(-h).translation()) / (2 * h);
  const Eigen::Vector3d v_imu = T_world_imu(0).linear().transpose() * v_world;
  EXPECT_LT((tw.v_imu_mps - v_imu).norm(), 1e-7) << tw.v_imu_mps.transpose() << " vs "
                                                  << v_imu.transpose();
}

TEST(EncoderTwist, AgreesWithWheelOdometryKinematics) {
  const api::WheelSample a = wheels(3.0, 4.0, 5.0), b = wheels(3.02, 4.13, 5.17);
  const EncoderTwist tw = encoder_twist(a, b, options_with(Eigen::Isometry3d::Identity()));
  const WheelTwist ref = wheel_twist(a, b, kR, kB);
  EXPECT_NEAR(tw.v_mps, ref.v_mps, 1e-12);
  EXPECT_NEAR(tw.omega_radps, ref.omega_radps, 1e-12);
}

TEST(EncoderTwist, ImpossibleWheelRateIsAJumpNotMotion) {
  // A counter reset from 100 rad to 0 in 10 ms: 10000 rad/s.
  const EncoderTwist tw =
      encoder_twist(wheels(1.0, 100.0, 100.0), wheels(1.01, 0.0, 100.05), options_with(Eigen::Isometry3d::Identity()));
  EXPECT_EQ(tw.status, EncoderStatus::kJump);
  EXPECT_FALSE(usable(tw.status));
  EXPECT_EQ(tw.v_mps, 0.0);
  EXPECT_EQ(tw.omega_radps, 0.0);
  EXPECT_TRUE(tw.v_imu_mps.isZero());
}

TEST(EncoderTwist, JustBelowTheRateLimitIsMotion) {
  EncoderTwistOptions o = options_with(Eigen::Isometry3d::Identity());
  o.max_wheel_rate_radps = 60.0;
  EXPECT_EQ(encoder_twist(wheels(1.0, 0, 0), wheels(1.01, 0.59, 0.59), o).status,
            EncoderStatus::kOk);
  EXPECT_EQ(encoder_twist(wheels(1.0, 0, 0), wheels(1.01, 0.61, 0.59), o).status,
            EncoderStatus::kJump);
}

TEST(EncoderTwist, KnownWrapPeriodIsUnwrappedAndReported) {
  EncoderTwistOptions o = options_with(Eigen::Isometry3d::Identity());
  o.wrap_period_rad = 2 * M_PI * 65536.0 / 4096.0;  // a 16-bit tick counter
  const double p = o.wrap_period_rad;
  const EncoderTwist tw = encoder_twist(wheels(1.0, p - 0.01, 5.0), wheels(1.01, 0.02, 5.03), o);
  EXPECT_EQ(tw.status, EncoderStatus::kWrapped);
  EXPECT_TRUE(usable(tw.status));
  EXPECT_NEAR(tw.left_rate_radps, 3.0, 1e-6);
  EXPECT_NEAR(tw.right_rate_radps, 3.0, 1e-6);
  // Backward through zero wraps the other way.
  const EncoderTwist back = encoder_twist(wheels(1.0, 0.01, 0.0), wheels(1.01, p - 0.02, 0.0), o);
  EXPECT_EQ(back.status, EncoderStatus::kWrapped);
  EXPECT_NEAR(back.left_rate_radps, -3.0, 1e-6);
}

TEST(EncoderTwist, WrapWithoutAKnownPeriodIsAJump) {
  const double p = 2 * M_PI * 65536.0 / 4096.0;
  const EncoderTwist tw =
      encoder_twist(wheels(1.0, p - 0.01, 5.0), wheels(1.01, 0.02, 5.03), options_with(Eigen::Isometry3d::Identity()));
  EXPECT_EQ(tw.status, EncoderStatus::kJump);
}

TEST(EncoderTwist, RepeatedOrBackwardStampIsReported) {
  EXPECT_EQ(encoder_twist(wheels(1.0, 0, 0), wheels(1.0, 0.1, 0.1), options_with(Eigen::Isometry3d::Identity())).status,
            EncoderStatus::kBadTimestamp);
  EXPECT_EQ(encoder_twist(wheels(1.0, 0, 0), wheels(0.99, 0.1, 0.1), options_with(Eigen::Isometry3d::Identity())).status,
            EncoderStatus::kBadTimestamp);
}

TEST(EncoderTwist, LongGapGivesTheMeanRateFlaggedAsGap) {
  const EncoderTwist tw =
      encoder_twist(wheels(1.0, 0, 0), wheels(2.0, 2.0, 4.0), options_with(Eigen::Isometry3d::Identity()));
  EXPECT_EQ(tw.status, EncoderStatus::kGap);
  EXPECT_TRUE(usable(tw.status));
  EXPECT_NEAR(tw.v_mps, kR * 3.0, 1e-9);
}

TEST(EncoderTwist, NonFiniteAnglesAreAJump) {
  EXPECT_EQ(encoder_twist(wheels(1.0, 0, 0), wheels(1.01, NAN, 0), options_with(Eigen::Isometry3d::Identity())).status,
            EncoderStatus::kJump);
}

}  // namespace
}  // namespace slam::odometry
