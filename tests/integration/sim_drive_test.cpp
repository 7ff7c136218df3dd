// The daemon's default drive chain without the daemon: the CANopen WheelDriver commands the
// simulated CiA 402 nodes over the virtual bus, and the nodes turn the simulated robot's wheels
// (sim::LiveWorld), their encoders reading the simulated wheel angles. A body velocity command
// must move the simulated robot accordingly.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>
#include <vector>

#include "drive/can/virtual_bus.hpp"
#include "drive/sim/cia402_node.hpp"
#include "drive/wheel_driver.hpp"
#include "sim/live_world.hpp"

namespace {

using namespace std::chrono_literals;

TEST(SimDriveTest, ABodyCommandOverCanopenMovesTheSimulatedRobot) {
  sim::LiveWorldOptions wo;
  wo.render = false;
  sim::LiveWorld live(wo, {});
  const api::Calibration calibration = live.calibration();

  drive::VirtualBus bus;
  auto node_bus = bus.open("drives");
  auto master_bus = bus.open("master");
  drive::sim::NodeHost host(*node_bus);
  drive::sim::Cia402NodeOptions left;
  left.node_id = 1;
  left.on_velocity = [&](double motor_radps) { live.set_left_wheel_speed(motor_radps / left.gear_ratio); };
  left.external_position_rad = [&] { return live.wheel_angles_rad().first * left.gear_ratio; };
  drive::sim::Cia402NodeOptions right = left;
  right.node_id = 2;
  right.on_velocity = [&](double motor_radps) { live.set_right_wheel_speed(motor_radps / right.gear_ratio); };
  right.external_position_rad = [&] { return live.wheel_angles_rad().second * right.gear_ratio; };
  host.add(left);
  host.add(right);
  ASSERT_FALSE(host.start());

  drive::DriverConfig config;
  config.kinematics.wheel_radius_m = calibration.wheel_radius_m;
  config.kinematics.track_width_m = calibration.track_width_m;
  auto driver = drive::make_canopen_driver(*master_bus, config);
  std::mutex m;
  std::vector<api::WheelSample> odometry;
  driver->set_encoder_callback([&](const api::WheelSample& s) {
    std::lock_guard<std::mutex> lock(m);
    odometry.push_back(s);
  });
  live.start();
  ASSERT_EQ(driver->start(), "");
  const api::StampedPose start = live.ground_truth();

  const auto end = std::chrono::steady_clock::now() + 3s;
  while (std::chrono::steady_clock::now() < end) {
    driver->command(0.3, 0.0);
    std::this_thread::sleep_for(100ms);
  }
  const api::StampedPose moved = live.ground_truth();
  driver->stop();
  live.stop();
  host.stop();

  const double driven = (moved.p - start.p).norm();
  EXPECT_GT(driven, 0.6);  // 3 s at 0.3 m/s, less the ramps
  EXPECT_LT(driven, 0.95);
  // The drives' encoders read the simulated wheels: odometry distance = ground-truth distance.
  std::lock_guard<std::mutex> lock(m);
  ASSERT_GT(odometry.size(), 100u);
  const double r = calibration.wheel_radius_m;
  const double wheel_distance =
      r * 0.5 * ((odometry.back().left_rad - odometry.front().left_rad) +
                 (odometry.back().right_rad - odometry.front().right_rad));
  EXPECT_NEAR(wheel_distance, driven, 0.08);
}

}  // namespace
