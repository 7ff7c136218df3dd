// The composition in sim mode, end to end without HTTP: teleop through the CommandArbiter moves the
// simulated robot over the simulated CiA 402 drives, the estimate follows the ground truth, the
// deadman and the e-stop stop it, stop() leaves the wheels at zero and writes the trajectory; a
// reset is not undone by a late estimate of the pipeline it replaced.
// Generous waits, no timing assertions.

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "drive_for.hpp"
#include "server/daemon/daemon.hpp"
#include "server/daemon/testing/scripted_pipelines.hpp"
#include "slam/geometry/stamped_pose.hpp"

namespace {

using namespace std::chrono_literals;
using server::daemon::Config;
using server::daemon::Daemon;
using server::daemon::Logger;
using server::daemon::LogLevel;

Logger quiet_logger() {
  return Logger(LogLevel::kWarn, [](LogLevel, const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); });
}

double planar_distance(const api::StampedPose& a, const api::StampedPose& b) {
  return std::hypot(a.p.x() - b.p.x(), a.p.y() - b.p.y());
}

using server::daemon::test::drive_for;

// Waits (bounded) until the robot's ground truth stands still.
bool wait_until_still(Daemon& d, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  api::StampedPose last = *d.ground_truth();
  while (std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(300ms);
    const api::StampedPose now = *d.ground_truth();
    if (planar_distance(now, last) < 0.002) return true;
    last = now;
  }
  return false;
}

TEST(DaemonTest, TeleopDrivesTheSimulatedRobotAndTheEstimateFollows) {
  Config c;
  const std::string tum = ::testing::TempDir() + "/robotd_daemon_test.tum";
  std::filesystem::remove(tum);
  c.trajectory_path = tum;
  Daemon d(c, quiet_logger());
  ASSERT_EQ(d.start(), "");
  ASSERT_TRUE(d.ground_truth().has_value());
  const api::StampedPose start = *d.ground_truth();

  // Teleop moves the robot; the estimate follows the ground truth.
  drive_for(d, 0.3, 0.2, 3000ms);
  const api::StampedPose moved = *d.ground_truth();
  EXPECT_GT(planar_distance(moved, start), 0.4);
  std::this_thread::sleep_for(200ms);
  const auto state = d.state_bus().state();
  ASSERT_GT(state.version, 0u);
  ASSERT_TRUE(state.value.ground_truth.has_value());
  const api::RobotState& s = state.value;
  EXPECT_NEAR(s.pose.x, s.ground_truth->x, 0.15);
  EXPECT_NEAR(s.pose.y, s.ground_truth->y, 0.15);
  EXPECT_NEAR(std::remainder(s.pose.yaw - s.ground_truth->yaw, 2 * M_PI), 0.0, 0.15);
  EXPECT_EQ(s.tracking, api::TrackingState::kTracking);
  EXPECT_FALSE(s.estop);
  ASSERT_EQ(s.drives.size(), 2u);
  EXPECT_GT(d.state_bus().trajectory_since(server::TrajectoryKind::kEstimated, 0).points.size(), 10u);
  EXPECT_GT(d.state_bus().trajectory_since(server::TrajectoryKind::kGroundTruth, 0).points.size(), 10u);
  // Each teleop hand-off was timed to its wheel command (30 messages in 3 s at 10 Hz).
  const std::string metrics = d.metrics_text();
  const auto at = metrics.find("robotd_teleop_to_wheel_command_seconds_count ");
  ASSERT_NE(at, std::string::npos) << metrics;
  EXPECT_GE(std::stoul(metrics.substr(at + std::string("robotd_teleop_to_wheel_command_seconds_count ").size())), 25u);

  // Deadman: no teleop for a while -> the robot stops by itself.
  EXPECT_TRUE(wait_until_still(d, 5s));
  const api::StampedPose rest = *d.ground_truth();
  std::this_thread::sleep_for(1000ms);
  EXPECT_LT(planar_distance(*d.ground_truth(), rest), 0.01);

  // E-stop: the robot stops while teleop keeps coming, and the state says so.
  drive_for(d, 0.3, 0.0, 1500ms);
  const api::StampedPose before_estop = *d.ground_truth();
  d.arbiter().estop();
  drive_for(d, 0.3, 0.0, 1500ms);  // ignored while latched
  EXPECT_TRUE(wait_until_still(d, 5s));
  const api::StampedPose stopped = *d.ground_truth();
  drive_for(d, 0.3, 0.0, 1000ms);
  EXPECT_LT(planar_distance(*d.ground_truth(), stopped), 0.01);
  EXPECT_LT(planar_distance(stopped, before_estop), 0.5);  // it braked, it did not drive on
  std::this_thread::sleep_for(200ms);
  EXPECT_TRUE(d.state_bus().state().value.estop);
  EXPECT_EQ(d.state_bus().state().value.mode, api::RobotMode::kEmergency);

  // Release, drive again: the drive is re-enabled.
  d.arbiter().release();
  std::this_thread::sleep_for(300ms);
  const api::StampedPose released = *d.ground_truth();
  drive_for(d, 0.3, 0.0, 2000ms);
  EXPECT_GT(planar_distance(*d.ground_truth(), released), 0.2);

  // stop(): wheels to zero, trajectory written.
  d.arbiter().teleop(api::TeleopCommand{0.3, 0.0});
  d.stop();
  const auto wheels = d.sim_wheel_speeds_radps();
  EXPECT_NEAR(wheels[0], 0.0, 0.05);
  EXPECT_NEAR(wheels[1], 0.0, 0.05);
  ASSERT_TRUE(std::filesystem::exists(tum));
  std::ifstream in(tum);
  std::string line;
  int poses = 0;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#') ++poses;
  EXPECT_GT(poses, 50);
  d.stop();  // idempotent
}

}  // namespace

namespace {

// The navigator in the composition: a goal 1 m ahead is reached on the simulated robot (the
// estimate is the wheel odometry), progress and the end come back through the listener, the map
// is published, and the e-stop ends a running goal.
TEST(DaemonTest, AGoalIsDrivenToAndTheEstopEndsTheNext) {
  Config c;
  Daemon d(c, quiet_logger());
  std::mutex m;
  std::vector<std::pair<std::string, api::GoalStatus>> reports;
  std::string last_reason;
  d.set_goal_progress_listener([&](const std::string& id, api::GoalStatus s, const std::string& reason, double, double) {
    std::lock_guard<std::mutex> lock(m);
    if (reports.empty() || reports.back() != std::make_pair(id, s)) reports.emplace_back(id, s);
    last_reason = reason;
  });
  ASSERT_EQ(d.start(), "");
  std::this_thread::sleep_for(1500ms);  // first estimates and depth frames
  const api::StampedPose start = *d.ground_truth();
  const double yaw = 2.0 * std::atan2(start.q_xyzw[2], start.q_xyzw[3]);
  api::Goal g;
  g.id = "g-1";
  g.x = start.p.x() + std::cos(yaw);
  g.y = start.p.y() + std::sin(yaw);
  g.yaw = yaw;
  ASSERT_EQ(d.start_goal(g), "");
  const auto reached = [&](const std::string& id, api::GoalStatus s) {
    std::lock_guard<std::mutex> lock(m);
    return std::find(reports.begin(), reports.end(), std::make_pair(id, s)) != reports.end();
  };
  for (int i = 0; i < 150 && !reached("g-1", api::GoalStatus::kSucceeded); ++i) std::this_thread::sleep_for(100ms);
  ASSERT_TRUE(reached("g-1", api::GoalStatus::kSucceeded)) << last_reason;
  EXPECT_TRUE(reached("g-1", api::GoalStatus::kActive));
  EXPECT_LT(std::hypot(d.ground_truth()->p.x() - g.x, d.ground_truth()->p.y() - g.y), 0.3);
  EXPECT_GT(d.state_bus().map().version, 0u);  // the grid went out for GET /map

  // NaN is refused with a reason; a running goal ends with the e-stop and the robot stops.
  api::Goal bad = g;
  bad.id = "g-2";
  bad.x = std::nan("");
  EXPECT_NE(d.start_goal(bad), "");
  api::Goal back = g;
  back.id = "g-3";
  back.x = start.p.x();
  back.y = start.p.y();
  ASSERT_EQ(d.start_goal(back), "");
  for (int i = 0; i < 50 && !reached("g-3", api::GoalStatus::kActive); ++i) std::this_thread::sleep_for(100ms);
  d.arbiter().estop();
  for (int i = 0; i < 30 && !reached("g-3", api::GoalStatus::kCanceled); ++i) std::this_thread::sleep_for(100ms);
  EXPECT_TRUE(reached("g-3", api::GoalStatus::kCanceled));
  EXPECT_TRUE(wait_until_still(d, 5s));
  d.stop();
}

}  // namespace

namespace {

using server::daemon::testing::ScriptedPipelines;

Eigen::Isometry3d planar(double x, double y, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  return T;
}

// The published state once it carries the estimate stamped `t` (the publisher runs at 30 Hz;
// the wait is a bound, not a timing assertion).
std::optional<api::RobotState> state_at(Daemon& d, api::Time t) {
  for (int i = 0; i < 200; ++i) {
    const api::RobotState s = d.state_bus().state().value;
    if (s.stamp == t) return s;
    std::this_thread::sleep_for(20ms);
  }
  return std::nullopt;
}

void expect_at(const api::RobotState& s, const Eigen::Isometry3d& want, const std::string& what) {
  EXPECT_NEAR(s.pose.x, want.translation().x(), 1e-6) << what;
  EXPECT_NEAR(s.pose.y, want.translation().y(), 1e-6) << what;
  EXPECT_NEAR(std::remainder(s.pose.yaw - std::atan2(want.linear()(1, 0), want.linear()(0, 0)), 2 * M_PI), 0.0, 1e-6)
      << what;
}

std::uint64_t metric(const std::string& text, const std::string& name) {
  const auto at = text.find("\n" + name + " ");
  if (at == std::string::npos) return UINT64_MAX;
  return std::stoull(text.substr(at + name.size() + 2));
}

// POST /slam/reset while the old pipeline still emits (its loop-closure thread, while the SLAM
// thread finishes it): that late estimate is dropped and counted, and the new run is anchored
// at the new pipeline's first estimate, at the pose the reset kept. Deterministic: the old
// pipeline is held inside finish() until its late estimate is out.
TEST(DaemonResetTest, AnOldPipelinesEstimateAfterAResetDoesNotAnchorTheNewRun) {
  Config c;
  c.nav_enabled = false;
  c.source.render = false;
  ScriptedPipelines pipelines;
  Daemon d(c, quiet_logger(), pipelines.seams());
  ASSERT_EQ(d.start(), "");
  ASSERT_TRUE(pipelines.wait_built(0));
  const Eigen::Isometry3d start = slam::geometry::to_isometry(*d.ground_truth());  // run 0's anchor

  // Run 0: anchored at its first estimate, then it moves 1 m and turns.
  const Eigen::Isometry3d A = planar(3.0, -2.0, 0.4);
  pipelines.emit(0, api::Time::from_seconds(100.0), A);
  const auto s1 = state_at(d, api::Time::from_seconds(100.0));
  ASSERT_TRUE(s1);
  expect_at(*s1, start, "run 0 anchored at the start pose");
  pipelines.emit(0, api::Time::from_seconds(101.0), A * planar(1.0, 0.0, 0.3));
  const auto s2 = state_at(d, api::Time::from_seconds(101.0));
  ASSERT_TRUE(s2);
  const Eigen::Isometry3d kept = start * planar(1.0, 0.0, 0.3);
  expect_at(*s2, kept, "run 0 moved");

  // The reset; pipeline 0 is finished by the SLAM thread and emits once more meanwhile, from
  // another thread, after the daemon's state was reset.
  pipelines.hold_finish(0);
  d.reset_slam();
  ASSERT_TRUE(pipelines.wait_finishing(0));
  std::thread loop_thread([&] { pipelines.emit(0, api::Time::from_seconds(102.0), A * planar(5.0, 4.0, -1.2)); });
  loop_thread.join();
  pipelines.release_finish(0);

  // The new pipeline, in a frame of its own: its first estimate is the pose the reset kept.
  ASSERT_TRUE(pipelines.wait_built(1));
  const Eigen::Isometry3d B = planar(-7.0, 1.0, 2.0);
  pipelines.emit(1, api::Time::from_seconds(103.0), B);
  const auto s3 = state_at(d, api::Time::from_seconds(103.0));
  ASSERT_TRUE(s3);
  expect_at(*s3, kept, "run 1 anchored at its own first estimate");
  pipelines.emit(1, api::Time::from_seconds(104.0), B * planar(0.5, 0.0, 0.0));
  const auto s4 = state_at(d, api::Time::from_seconds(104.0));
  ASSERT_TRUE(s4);
  expect_at(*s4, kept * planar(0.5, 0.0, 0.0), "run 1 moved");
  EXPECT_EQ(metric(d.metrics_text(), "robotd_slam_stale_estimates_total"), 1u) << d.metrics_text();
  EXPECT_EQ(metric(d.metrics_text(), "robotd_slam_resets_total"), 1u);
  d.stop();
}

}  // namespace
