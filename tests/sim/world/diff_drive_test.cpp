#include "sim/diff_drive.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace sim {
namespace {

TEST(DiffDriveTest, EqualWheelSpeedsDriveStraight) {
  DiffDriveRobot robot({});
  robot.reset(0, 0, 0);
  const double rate = 10.0;
  robot.set_wheel_speeds(rate, rate);
  for (int i = 0; i < 3000; ++i) robot.step(0.001);
  // Acceleration phase: 10 / 40 = 0.25 s at the limit, then constant speed.
  const double r = robot.options().wheel_radius_m;
  const double expected = r * (0.5 * 40.0 * 0.25 * 0.25 + rate * (3.0 - 0.25));
  EXPECT_NEAR(robot.body().x_m, expected, 1e-6);
  EXPECT_NEAR(robot.body().y_m, 0.0, 1e-12);
  EXPECT_NEAR(robot.body().v_mps, r * rate, 1e-12);
  EXPECT_NEAR(robot.left_angle_rad(), expected / r, 1e-6);
}

TEST(DiffDriveTest, OppositeWheelSpeedsTurnInPlace) {
  DiffDriveRobot robot({});
  robot.reset(1, 2, 0);
  const Eigen::Vector2d w = robot.wheel_rates_for(0.0, 0.5);
  robot.set_wheel_speeds(w.x(), w.y());
  for (int i = 0; i < 2000; ++i) robot.step(0.001);
  EXPECT_NEAR(robot.body().x_m, 1.0, 1e-9);
  EXPECT_NEAR(robot.body().y_m, 2.0, 1e-9);
  EXPECT_NEAR(robot.body().omega_radps, 0.5, 1e-9);
  EXPECT_GT(robot.body().yaw_rad, 0.8);
}

TEST(DiffDriveTest, ConstantTurnFollowsACircle) {
  DiffDriveRobot robot({});
  robot.reset(0, 0, 0);
  const Eigen::Vector2d w = robot.wheel_rates_for(0.5, 0.25);  // radius 2 m
  robot.set_wheel_speeds(w.x(), w.y());
  for (int i = 0; i < 20000; ++i) robot.step(0.001);
  // Whatever the start transient, a steady circle of radius v/omega = 2 m has its centre fixed:
  const auto& b = robot.body();
  const double cx = b.x_m - 2.0 * std::sin(b.yaw_rad), cy = b.y_m + 2.0 * std::cos(b.yaw_rad);
  robot.step(0.001);
  for (int i = 0; i < 5000; ++i) robot.step(0.001);
  const auto& b2 = robot.body();
  EXPECT_NEAR(b2.x_m - 2.0 * std::sin(b2.yaw_rad), cx, 1e-6);
  EXPECT_NEAR(b2.y_m + 2.0 * std::cos(b2.yaw_rad), cy, 1e-6);
}

TEST(DiffDriveTest, SpinningWheelTurnsWithoutMovingTheBody) {
  DiffDriveRobot robot({});
  robot.reset(0, 0, 0);
  robot.set_slip({1.0, 1.0});  // both wheels on ice
  robot.set_wheel_speeds(10, 10);
  for (int i = 0; i < 1000; ++i) robot.step(0.001);
  EXPECT_GT(robot.left_angle_rad(), 5.0);
  EXPECT_NEAR(robot.body().x_m, 0.0, 1e-12);
}

TEST(DiffDriveTest, OneSlippingWheelMakesTheBodyTurn) {
  DiffDriveRobot robot({});
  robot.reset(0, 0, 0);
  robot.set_slip({0.5, 0.0});  // left wheel loses half its grip
  robot.set_wheel_speeds(10, 10);
  for (int i = 0; i < 1000; ++i) robot.step(0.001);
  EXPECT_NEAR(robot.left_angle_rad(), robot.right_angle_rad(), 1e-9);  // encoders agree
  EXPECT_GT(robot.body().yaw_rad, 0.1);                                // but the body turned left
}

TEST(DiffDriveTest, CommandsAreClampedToTheSpeedLimit) {
  DiffDriveRobot robot({});
  robot.set_wheel_speeds(1000, -1000);
  for (int i = 0; i < 5000; ++i) robot.step(0.001);
  EXPECT_DOUBLE_EQ(robot.left_rate_radps(), robot.options().max_wheel_speed_radps);
  EXPECT_DOUBLE_EQ(robot.right_rate_radps(), -robot.options().max_wheel_speed_radps);
}

}  // namespace
}  // namespace sim
