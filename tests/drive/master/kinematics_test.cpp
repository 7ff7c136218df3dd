#include "drive/kinematics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

namespace drive {
namespace {

TEST(KinematicsTest, RoundTripAndUnits) {
  DiffDriveConfig c;
  c.wheel_radius_m = 0.1;
  c.track_width_m = 0.5;
  c.gear_ratio = 20.0;
  c.counts_per_motor_rev = 4096.0;
  c.right_polarity = -1;
  const DiffDriveKinematics k(c);
  for (double v : {-1.0, 0.0, 0.3, 1.2}) {
    for (double w : {-2.0, 0.0, 0.7}) {
      const BodyVelocity b = k.to_body(k.to_wheels({v, w}));
      EXPECT_NEAR(b.v_mps, v, 1e-12);
      EXPECT_NEAR(b.omega_radps, w, 1e-12);
    }
  }
  const WheelSpeeds spin = k.to_wheels({0.0, 1.0});  // turning left: right wheel forward
  EXPECT_NEAR(spin.right_radps, 2.5, 1e-12);
  EXPECT_NEAR(spin.left_radps, -2.5, 1e-12);
  // One wheel revolution per second = 20 motor revolutions = 81920 counts/s.
  EXPECT_NEAR(k.wheel_to_counts_per_s(0, 2 * std::numbers::pi), 81920.0, 1e-6);
  EXPECT_NEAR(k.wheel_to_counts_per_s(1, 2 * std::numbers::pi), -81920.0, 1e-6);  // mirrored motor
  EXPECT_NEAR(k.counts_per_s_to_wheel(1, -81920.0), 2 * std::numbers::pi, 1e-12);
  EXPECT_NEAR(k.counts_to_wheel_rad(0, 81920.0), 2 * std::numbers::pi, 1e-12);
}

TEST(KinematicsTest, RejectsBadGeometry) {
  DiffDriveConfig c;
  c.wheel_radius_m = 0.0;
  EXPECT_THROW(DiffDriveKinematics{c}, std::invalid_argument);
  c = {};
  c.track_width_m = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(DiffDriveKinematics{c}, std::invalid_argument);
  c = {};
  c.left_polarity = 0;
  EXPECT_THROW(DiffDriveKinematics{c}, std::invalid_argument);
}

TEST(RateLimiterTest, JerkAndAccelerationLimitedWithoutOvershoot) {
  AxisLimits l;
  l.max_velocity_radps = 10.0;
  l.max_accel_radps2 = 5.0;
  l.max_decel_radps2 = 8.0;
  l.max_jerk_radps3 = 50.0;
  RateLimiter r(l);
  const double dt = 0.01;
  double v_prev = 0.0, a_prev = 0.0;
  int steps = 0;
  for (; steps < 1000 && r.velocity() != 6.0; ++steps) {
    r.step(6.0, dt);
    const double a = (r.velocity() - v_prev) / dt;
    EXPECT_LE(a, l.max_accel_radps2 + 1e-9) << steps;
    EXPECT_LE(r.velocity(), 6.0) << "overshoot at " << steps;
    if (r.velocity() != 6.0) {
      EXPECT_LE(std::abs(r.acceleration() - a_prev), l.max_jerk_radps3 * dt + 1e-9) << steps;
    }
    v_prev = r.velocity();
    a_prev = r.acceleration();
  }
  EXPECT_EQ(r.velocity(), 6.0);
  // 6 rad/s at 5 rad/s^2 takes 1.2 s plus the jerk phases (0.1 s each): about 1.3 s.
  EXPECT_GT(steps, 120);
  EXPECT_LT(steps, 160);
  // Target beyond the limit: clamped to the velocity limit.
  for (int i = 0; i < 1000; ++i) r.step(1e6, dt);
  EXPECT_EQ(r.velocity(), 10.0);
  // Down to zero within the deceleration limit.
  v_prev = r.velocity();
  for (int i = 0; i < 1000 && r.velocity() != 0.0; ++i) {
    r.step(0.0, dt);
    EXPECT_GE((r.velocity() - v_prev) / dt, -l.max_decel_radps2 - 1e-9);
    EXPECT_GE(r.velocity(), 0.0);
    v_prev = r.velocity();
  }
  EXPECT_EQ(r.velocity(), 0.0);
  // NaN target: treated as zero.
  r.reset(3.0);
  r.step(std::numeric_limits<double>::quiet_NaN(), dt);
  EXPECT_LT(r.velocity(), 3.0);
}

TEST(RateLimiterTest, AccelerationOnlyWhenJerkIsZero) {
  AxisLimits l;
  l.max_accel_radps2 = 2.0;
  l.max_jerk_radps3 = 0.0;
  RateLimiter r(l);
  r.step(1.0, 0.1);
  EXPECT_NEAR(r.velocity(), 0.2, 1e-12);
  for (int i = 0; i < 10; ++i) r.step(1.0, 0.1);
  EXPECT_EQ(r.velocity(), 1.0);
}

TEST(EncoderAccumulatorTest, WrapsAroundAt2To31) {
  EncoderAccumulator e;
  const std::int32_t max = std::numeric_limits<std::int32_t>::max();
  EXPECT_EQ(e.update(max - 100), 0);
  EXPECT_EQ(e.update(max), 100);
  EXPECT_EQ(e.update(std::numeric_limits<std::int32_t>::min() + 99), 200);  // crossed 2^31
  EXPECT_EQ(e.update(std::numeric_limits<std::int32_t>::min()), 101);
  EXPECT_EQ(e.update(max - 1000), 101 - 1001);  // back across the wrap
  // Backwards across the wrap, step by step: the total is the sum of the steps.
  EncoderAccumulator b;
  std::int32_t raw = std::numeric_limits<std::int32_t>::min() + 5000;
  b.update(raw);
  std::int64_t expected = 0;
  for (int i = 0; i < 100; ++i) {
    raw = static_cast<std::int32_t>(static_cast<std::uint32_t>(raw) - 123u);
    expected -= 123;
    EXPECT_EQ(b.update(raw), expected);
  }
}

}  // namespace
}  // namespace drive
