#include "sim/path.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace sim {
namespace {

// A circle of radius 2 m driven at 0.5 m/s, sampled at 40 Hz like the OpenLORIS ground truth,
// after one second standing still and two seconds of constant acceleration (it starts at rest).
// At full speed, the arc length is speed * (t - 2).
std::vector<PlanarPose> circle(double speed = 0.5, double radius = 2.0, double duration = 30.0) {
  std::vector<PlanarPose> out;
  for (double t = 0; t <= duration; t += 0.025) {
    const double s = t < 1.0 ? 0.0 : (t < 3.0 ? speed * (t - 1.0) * (t - 1.0) / 4.0 : speed * (t - 2.0));
    const double a = s / radius;
    out.push_back({t, radius * std::sin(a), radius * (1 - std::cos(a)), a});
  }
  return out;
}

TEST(ReferencePathTest, RecoversSpeedAndYawRateOfACircle) {
  const ReferencePath path(circle());
  for (double t = 3.5; t < 29.0; t += 1.7) {
    const PathReference r = path.at(t);
    EXPECT_NEAR(r.v_mps, 0.5, 1e-3) << t;
    EXPECT_NEAR(r.omega_radps, 0.25, 1e-3) << t;
    EXPECT_NEAR(r.x_m, 2.0 * std::sin(0.25 * (t - 2.0)), 1e-3);
  }
}

TEST(ReferencePathTest, UnwrapsYawAcrossPi) {
  const ReferencePath path(circle(0.5, 2.0, 60.0));  // more than a full turn
  EXPECT_NEAR(path.at(20.0).omega_radps, 0.25, 1e-3);  // yaw passes pi near t = 14.6 s
  EXPECT_NEAR(path.at(14.6).omega_radps, 0.25, 1e-3);
}

TEST(ReferencePathTest, RejectsBadInput) {
  EXPECT_THROW(ReferencePath({{0, 0, 0, 0}, {1, 1, 0, 0}}), std::invalid_argument);
  EXPECT_THROW(ReferencePath({{0, 0, 0, 0}, {1, 1, 0, 0}, {1, 2, 0, 0}}), std::invalid_argument);
}

TEST(FeasibilityTest, FlagsAPathFasterThanTheWheels) {
  const DiffDriveOptions robot;
  const FeasibilityReport ok = check_feasibility(ReferencePath(circle(0.5)), robot);
  EXPECT_TRUE(ok.feasible) << ok.summary();
  const FeasibilityReport fast = check_feasibility(ReferencePath(circle(4.0)), robot);
  EXPECT_FALSE(fast.feasible);
  EXPECT_GT(fast.worst_wheel_speed_radps, robot.max_wheel_speed_radps);
  EXPECT_NE(fast.summary().find("exceeds"), std::string::npos);
}

TEST(PathFollowerTest, TracksTheCircleWithinCentimetres) {
  const ReferencePath path(circle());
  const DiffDriveOptions options;
  const PathFollower follower(path, options);
  DiffDriveRobot robot(options);
  robot.reset(0, 0, 0);
  double worst = 0;
  for (int i = 0; i < 30000; ++i) {
    const double t = i * 0.001;
    if (i % 10 == 0) {
      const Eigen::Vector2d cmd = follower.command(t, robot.body());
      robot.set_wheel_speeds(cmd.x(), cmd.y());
    }
    robot.step(0.001);
    if (t > 3.0) {
      const PathReference r = path.at(t + 0.001);
      worst = std::max(worst, std::hypot(r.x_m - robot.body().x_m, r.y_m - robot.body().y_m));
    }
  }
  EXPECT_LT(worst, 0.03);
}

}  // namespace
}  // namespace sim
