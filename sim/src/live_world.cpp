#include "sim/live_world.hpp"

#include <chrono>
#include <stdexcept>

#include "sim/recorder.hpp"
#include "sim/render/rng.hpp"

namespace sim {
namespace {

api::StampedPose to_stamped(api::Time t, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  return api::StampedPose{t, T.translation(), Eigen::Vector4d(q.x(), q.y(), q.z(), q.w())};
}

}  // namespace

LiveWorldOptions::LiveWorldOptions() { render_options.intrinsics = default_camera_intrinsics(); }

LiveWorld::LiveWorld(const LiveWorldOptions& options, LiveCallbacks callbacks)
    : options_(options), callbacks_(std::move(callbacks)) {
  if (options.speed_factor < 0.0) throw std::invalid_argument("live world: speed factor must be >= 0");
  if (options.scenario == "follow") throw std::invalid_argument("live world: 'follow' needs a recorded path; pick a world scenario");
  ScenarioOptions so;
  so.seed = options.seed;
  scenario_ = make_scenario(options.scenario, so);
  const PlanarPose& start = scenario_.path.front();
  world_ = std::make_unique<World>(scenario_.world_options, start.x_m, start.y_m, start.yaw_rad);
  if (options.render) renderer_ = std::make_unique<render::Renderer>(options.render_options);
  truth_ = to_stamped(scenario_.world_options.start_time, world_->T_world_body());

  world_->set_controller([this](double, const BodyState&) {
    std::lock_guard<std::mutex> lock(mutex_);
    left_angle_ = world_->robot().left_angle_rad();
    right_angle_ = world_->robot().right_angle_rad();
    return Eigen::Vector2d(left_cmd_, right_cmd_);
  });
  WorldCallbacks cb;
  cb.on_imu = [this](const api::ImuSample& s) {
    if (callbacks_.on_imu) callbacks_.on_imu(s);
  };
  cb.on_wheels = [this](const api::WheelSample& s) {
    if (callbacks_.on_wheels) callbacks_.on_wheels(s);
  };
  cb.on_ground_truth = [this](api::Time t, const Eigen::Isometry3d& T) {
    const api::StampedPose p = to_stamped(t, T);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      truth_ = p;
    }
    if (callbacks_.on_ground_truth) callbacks_.on_ground_truth(p);
  };
  cb.on_camera = [this](api::Time t, const Eigen::Isometry3d& T_world_camera) {
    if (!renderer_) return;
    const auto frame_index = frames_.fetch_add(1);
    render::RenderedFrame f = renderer_->render(
        scenario_.world->scene, t + (-scenario_.world_options.camera_time_offset_s),
        slam::geometry::SE3(slam::geometry::SO3::from_matrix(T_world_camera.linear()), T_world_camera.translation()),
        render::frame_seed(options_.seed, frame_index));
    if (callbacks_.on_frame) callbacks_.on_frame(api::ImageFrame{t, std::move(f.color), std::move(f.depth)});
  };
  world_->set_callbacks(std::move(cb));
}

LiveWorld::~LiveWorld() { stop(); }

void LiveWorld::start() {
  if (running_.exchange(true)) return;
  stop_ = false;
  thread_ = std::thread([this] { run(); });
}

void LiveWorld::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  running_ = false;
}

void LiveWorld::set_wheel_speeds(double left_radps, double right_radps) {
  std::lock_guard<std::mutex> lock(mutex_);
  left_cmd_ = left_radps;
  right_cmd_ = right_radps;
}

void LiveWorld::set_left_wheel_speed(double radps) {
  std::lock_guard<std::mutex> lock(mutex_);
  left_cmd_ = radps;
}

void LiveWorld::set_right_wheel_speed(double radps) {
  std::lock_guard<std::mutex> lock(mutex_);
  right_cmd_ = radps;
}

std::pair<double, double> LiveWorld::wheel_angles_rad() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return {left_angle_, right_angle_};
}

void LiveWorld::advance_to(double t_s) {
  if (running_) throw std::logic_error("live world: advance_to while running");
  world_->advance_to(t_s);
  sim_time_s_ = world_->time_s();
}

api::StampedPose LiveWorld::ground_truth() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return truth_;
}

api::Calibration LiveWorld::calibration() const {
  return world_->calibration(options_.render_options.intrinsics);
}

void LiveWorld::run() {
  using clock = std::chrono::steady_clock;
  constexpr double kChunk = 0.01;  // s of sim time per step of the loop
  const auto wall0 = clock::now();
  const double sim0 = world_->time_s();
  while (!stop_) {
    const double target = world_->time_s() + kChunk;
    world_->advance_to(target);
    sim_time_s_ = world_->time_s();
    if (options_.speed_factor > 0.0) {
      const auto due = wall0 + std::chrono::duration_cast<clock::duration>(
                                   std::chrono::duration<double>((target - sim0) / options_.speed_factor));
      std::this_thread::sleep_until(due);
    }
  }
}

}  // namespace sim
