#include "sim/world.hpp"

#include <cmath>
#include <stdexcept>

namespace sim {
namespace {

// Index of the first sample of a stream of `rate` that is due at or before sim time t.
bool due(std::int64_t index, double rate_hz, double t_s) {
  return static_cast<double>(index) / rate_hz <= t_s + 1e-9;
}

}  // namespace

Eigen::Isometry3d CameraMount::T_body_camera() const {
  const double th = tilt_down_deg * M_PI / 180.0;
  Eigen::Matrix3d R;
  // Columns: the camera's x (right), y (down), z (forward, tilted down) in the body frame.
  R.col(0) = Eigen::Vector3d(0.0, -1.0, 0.0);
  R.col(1) = Eigen::Vector3d(-std::sin(th), 0.0, -std::cos(th));
  R.col(2) = Eigen::Vector3d(std::cos(th), 0.0, -std::sin(th));
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = Eigen::Vector3d(x_m, y_m, z_m);
  return T;
}

Eigen::Isometry3d planar_pose(double x_m, double y_m, double yaw_rad) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x_m, y_m, 0.0);
  return T;
}

World::World(const WorldOptions& options, double x_m, double y_m, double yaw_rad)
    : options_(options),
      robot_(options.robot),
      imu_(options.imu, Random(options.seed).split().next_u64()),
      encoders_(options.encoders) {
  if (!(options.physics_rate_hz >= 200.0)) {
    throw std::invalid_argument("world: physics rate must be >= 200 Hz");
  }
  for (const auto& e : options.slip_events) {
    if (!(e.t_end_s > e.t_start_s)) throw std::invalid_argument("world: slip event ends before it starts");
  }
  robot_.reset(x_m, y_m, yaw_rad);
}

void World::set_wheel_speeds(double left_radps, double right_radps) {
  robot_.set_wheel_speeds(left_radps, right_radps);
}

Eigen::Isometry3d World::T_world_body() const {
  const BodyState& b = robot_.body();
  return planar_pose(b.x_m, b.y_m, b.yaw_rad);
}

WheelSlip World::slip_at(double t_s) const {
  WheelSlip slip;
  for (const auto& e : options_.slip_events) {
    if (t_s >= e.t_start_s && t_s < e.t_end_s) {
      slip.left += e.slip.left;
      slip.right += e.slip.right;
    }
  }
  return slip;
}

void World::emit_due(double t_s) {
  const api::Time now = stamp(t_s);
  if (due(next_imu_, options_.imu.rate_hz, t_s)) {
    ++next_imu_;
    PlanarMotion m;
    if (imu_sum_dt_ > 0.0) {
      m.v_mps = imu_sum_.v_mps / imu_sum_dt_;
      m.accel_mps2 = imu_sum_.accel_mps2 / imu_sum_dt_;
      m.omega_radps = imu_sum_.omega_radps / imu_sum_dt_;
      m.alpha_radps2 = imu_sum_.alpha_radps2 / imu_sum_dt_;
      m.centripetal_mps2 = imu_sum_.centripetal_mps2 / imu_sum_dt_;
    }
    imu_sum_ = PlanarMotion{};
    imu_sum_dt_ = 0.0;
    Eigen::Vector3d omega, force;
    true_imu_reading(m, options_.T_body_imu, options_.imu.gravity_mps2, &omega, &force);
    if (callbacks_.on_imu) callbacks_.on_imu(imu_.sample(now + options_.imu_time_offset_s, omega, force));
  }
  if (due(next_wheels_, options_.encoders.rate_hz, t_s)) {
    ++next_wheels_;
    if (callbacks_.on_wheels) {
      callbacks_.on_wheels(encoders_.sample(now, robot_.left_angle_rad(), robot_.right_angle_rad()));
    }
  }
  if (due(next_gt_, options_.ground_truth_rate_hz, t_s)) {
    ++next_gt_;
    if (callbacks_.on_ground_truth) callbacks_.on_ground_truth(now, T_world_body());
  }
  if (due(next_camera_, options_.camera_rate_hz, t_s)) {
    ++next_camera_;
    if (callbacks_.on_camera) {
      callbacks_.on_camera(now + options_.camera_time_offset_s,
                           T_world_body() * options_.camera.T_body_camera());
    }
  }
}

void World::advance_to(double t_s) {
  const double dt = 1.0 / options_.physics_rate_hz;
  const std::int64_t steps_per_control = static_cast<std::int64_t>(options_.physics_rate_hz / 100.0);
  while (time_s() <= t_s - 0.5 * dt) {
    const double t = time_s();
    emit_due(t);
    if (controller_ && step_ % steps_per_control == 0) {
      const Eigen::Vector2d cmd = controller_(t, robot_.body());
      robot_.set_wheel_speeds(cmd.x(), cmd.y());
    }
    robot_.set_slip(slip_at(t));
    robot_.step(dt);
    const BodyState& b = robot_.body();
    // Means over the IMU interval of what the integration used, so that integrating the ideal
    // IMU reproduces the motion.
    imu_sum_.v_mps += b.step_v_mps * dt;
    imu_sum_.accel_mps2 += b.accel_mps2 * dt;
    imu_sum_.omega_radps += b.step_omega_radps * dt;
    imu_sum_.alpha_radps2 += b.alpha_radps2 * dt;
    imu_sum_.centripetal_mps2 += b.step_v_mps * b.step_omega_radps * dt;
    imu_sum_dt_ += dt;
    ++step_;
  }
}

api::Calibration World::calibration(const api::CameraIntrinsics& intrinsics) const {
  api::Calibration c;
  c.camera = intrinsics;
  c.depth_scale = 5000.0;
  c.T_body_camera = options_.camera.T_body_camera();
  c.T_body_imu = options_.T_body_imu;
  c.wheel_radius_m = options_.robot.wheel_radius_m;
  c.track_width_m = options_.robot.track_width_m;
  c.encoder_ticks_per_rev = options_.encoders.counts_per_rev;
  // Rate from differenced quantized angles: one count over one period, uniform error on both ends.
  c.wheel_speed_noise_radps =
      2.0 * M_PI / options_.encoders.counts_per_rev * options_.encoders.rate_hz / std::sqrt(6.0);
  c.imu = options_.imu.noise;
  c.camera_imu_time_offset_s = options_.imu_time_offset_s - options_.camera_time_offset_s;
  return c;
}

std::vector<api::SlipInterval> World::slip_intervals() const {
  std::vector<api::SlipInterval> out;
  for (const auto& e : options_.slip_events) {
    api::SlipInterval s;
    s.t_start = stamp(e.t_start_s);
    s.t_end = stamp(e.t_end_s);
    const bool l = e.slip.left != 0.0, r = e.slip.right != 0.0;
    s.wheel = l && r ? api::SlipInterval::Wheel::kBoth
                     : (l ? api::SlipInterval::Wheel::kLeft : api::SlipInterval::Wheel::kRight);
    out.push_back(s);
  }
  return out;
}

}  // namespace sim
