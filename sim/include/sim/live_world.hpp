#pragma once
/// @file
/// The simulator in live mode: a scenario's world stepped in real time (or faster) on its own
/// thread, sensor samples out through callbacks, wheel speed commands in. The daemon's default
/// source and the end-to-end tests use it; the simulated CiA 402 drive node turns its wheels.

#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <utility>

#include "api/samples.hpp"
#include "sim/render/renderer.hpp"
#include "sim/scenario.hpp"

namespace sim {

struct LiveWorldOptions {
  std::string scenario = "in_ge_quad";  ///< whose world (scene, start, slips, friction) to use
  std::uint64_t seed = 1;
  /// Sim seconds per wall second; 0 runs as fast as the machine allows. (default 1: real time)
  double speed_factor = 1.0;
  bool render = true;             ///< render camera frames (false: IMU, wheels, ground truth only)
  render::RenderOptions render_options;  ///< intrinsics default to default_camera_intrinsics()
  LiveWorldOptions();
};

/// Sample sinks; called on the LiveWorld's thread, in time order. Keep them short (queue the
/// sample and return): they pace the simulation.
struct LiveCallbacks {
  std::function<void(const api::ImuSample&)> on_imu;
  std::function<void(const api::WheelSample&)> on_wheels;
  std::function<void(const api::ImageFrame&)> on_frame;
  std::function<void(const api::StampedPose& T_world_body)> on_ground_truth;
};

class LiveWorld {
 public:
  /// Builds the scenario's world; throws std::invalid_argument for an unknown scenario.
  LiveWorld(const LiveWorldOptions& options, LiveCallbacks callbacks);
  ~LiveWorld();  ///< stops the thread
  LiveWorld(const LiveWorld&) = delete;
  LiveWorld& operator=(const LiveWorld&) = delete;

  void start();
  void stop();
  bool running() const { return running_.load(); }

  /// Wheel rate commands (rad/s, positive forward); thread-safe, applied within 10 ms of sim time.
  void set_wheel_speeds(double left_radps, double right_radps);
  /// One wheel's rate command, leaving the other's as it is (a drive per wheel, as on CAN).
  void set_left_wheel_speed(double radps);
  void set_right_wheel_speed(double radps);
  /// The true accumulated wheel angles (rad), as of the last 10 ms control step; thread-safe.
  /// What a drive's motor encoder measures (the encoder model's quantization aside).
  std::pair<double, double> wheel_angles_rad() const;
  /// Runs the world up to sim time t_s synchronously (only while the thread is not running):
  /// for tests and for stepping faster than real time under the caller's control.
  void advance_to(double t_s);

  /// Sim time (s since start) reached so far.
  double time_s() const { return sim_time_s_.load(); }
  /// Latest true pose of the body.
  api::StampedPose ground_truth() const;
  /// The calibration of the simulated sensors.
  api::Calibration calibration() const;
  const Scenario& scenario() const { return scenario_; }
  /// Number of frames rendered so far.
  std::size_t frames() const { return frames_.load(); }

 private:
  void run();

  LiveWorldOptions options_;
  LiveCallbacks callbacks_;
  Scenario scenario_;
  std::unique_ptr<World> world_;
  std::unique_ptr<render::Renderer> renderer_;

  mutable std::mutex mutex_;  // guards the commands, the wheel angles and truth_
  double left_cmd_ = 0.0, right_cmd_ = 0.0;
  double left_angle_ = 0.0, right_angle_ = 0.0;
  api::StampedPose truth_;

  std::atomic<bool> running_{false};
  std::atomic<bool> stop_{false};
  std::atomic<double> sim_time_s_{0.0};
  std::atomic<std::size_t> frames_{0};
  std::thread thread_;
};

}  // namespace sim
