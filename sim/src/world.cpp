#include "sim/world.hpp"

#include <cmath>
#include <algorithm>
#include <stdexcept>

#include "slam/geometry/so3.hpp"

namespace sim {
namespace {

// Whether sample `index` of a stream at `rate_hz` is due at sim time t.
bool due(std::int64_t index, double rate_hz, double t_s) {
  return static_cast<double>(index) / rate_hz <= t_s + 1e-9;
}

constexpr double kDefaultFriction = 0.8;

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
  update_pose_3d();
  const Eigen::Isometry3d T_world_imu = T_world_body_ * options_.T_body_imu;
  p_imu_prev_ = T_world_imu.translation();
  R_world_imu_prev_ = T_world_imu.linear();
}

void World::set_wheel_speeds(double left_radps, double right_radps) {
  robot_.set_wheel_speeds(left_radps, right_radps);
}

Eigen::Isometry3d World::T_world_body() const { return T_world_body_; }

void World::update_pose_3d() {
  const BodyState& b = robot_.body();
  if (!options_.floor_height_m) {
    T_world_body_ = planar_pose(b.x_m, b.y_m, b.yaw_rad);
    robot_.set_ground_scale(1.0);
    return;
  }
  // On a sloped floor: body z along the surface normal, body x the heading on the surface. The
  // slope is taken between points half a body length (and half a track) to either side, as the
  // wheels and the caster span it, so the body pitches over a kink in the floor gradually.
  const double h = 0.5 * std::min(options_.robot.body_length_m, options_.robot.track_width_m);
  const auto& H = options_.floor_height_m;
  const double z = H(b.x_m, b.y_m);
  const double hx = (H(b.x_m + h, b.y_m) - H(b.x_m - h, b.y_m)) / (2 * h);
  const double hy = (H(b.x_m, b.y_m + h) - H(b.x_m, b.y_m - h)) / (2 * h);
  const Eigen::Vector3d normal = Eigen::Vector3d(-hx, -hy, 1.0).normalized();
  const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
  const Eigen::Vector3d forward = Eigen::Vector3d(c, s, hx * c + hy * s).normalized();
  const Eigen::Vector3d x_axis = (forward - forward.dot(normal) * normal).normalized();
  T_world_body_ = Eigen::Isometry3d::Identity();
  T_world_body_.linear().col(0) = x_axis;
  T_world_body_.linear().col(1) = normal.cross(x_axis);
  T_world_body_.linear().col(2) = normal;
  T_world_body_.translation() = Eigen::Vector3d(b.x_m, b.y_m, z);
  robot_.set_ground_scale(std::hypot(x_axis.x(), x_axis.y()));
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

void World::track_traction_slip(double t_s) {
  // Forced events are reported as events; here only the friction model's slips.
  const double threshold = options_.slip_report_threshold_mps;
  const WheelSlip forced = robot_.slip();
  const auto track = [&](double slip_speed, bool is_forced, double& open, api::SlipInterval::Wheel w) {
    const bool slipping = !is_forced && slip_speed > threshold;
    if (slipping && open < 0.0) open = t_s;
    if (!slipping && open >= 0.0) {
      traction_slips_.push_back({stamp(open), stamp(t_s), w});
      open = -1.0;
    }
  };
  track(robot_.slip_speed_left_mps(), forced.left != 0.0, slip_open_left_, api::SlipInterval::Wheel::kLeft);
  track(robot_.slip_speed_right_mps(), forced.right != 0.0, slip_open_right_, api::SlipInterval::Wheel::kRight);
}

void World::emit_due(double t_s) {
  const api::Time now = stamp(t_s);
  if (due(next_imu_, options_.imu.rate_hz, t_s)) {
    ++next_imu_;
    // Means over the interval since the previous sample; at t = 0, the body at rest.
    Eigen::Vector3d omega = Eigen::Vector3d::Zero();
    Eigen::Vector3d force = (T_world_body_ * options_.T_body_imu).linear().transpose() *
                            Eigen::Vector3d(0, 0, options_.imu.gravity_mps2);
    if (imu_sum_dt_ > 0.0) {
      omega = imu_angle_sum_ / imu_sum_dt_;
      force = imu_force_sum_ / imu_sum_dt_;
    }
    imu_angle_sum_.setZero();
    imu_force_sum_.setZero();
    imu_sum_dt_ = 0.0;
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
    if (callbacks_.on_ground_truth) callbacks_.on_ground_truth(now, T_world_body_);
  }
  if (due(next_camera_, options_.camera_rate_hz, t_s)) {
    ++next_camera_;
    if (callbacks_.on_camera) {
      callbacks_.on_camera(now + options_.camera_time_offset_s,
                           T_world_body_ * options_.camera.T_body_camera());
    }
  }
}

void World::advance_to(double t_s) {
  const double dt = 1.0 / options_.physics_rate_hz;
  const std::int64_t steps_per_control = static_cast<std::int64_t>(options_.physics_rate_hz / 100.0);
  const Eigen::Vector3d g_up(0.0, 0.0, options_.imu.gravity_mps2);
  while (time_s() <= t_s - 0.5 * dt) {
    const double t = time_s();
    emit_due(t);
    if (controller_ && step_ % steps_per_control == 0) {
      const Eigen::Vector2d cmd = controller_(t, robot_.body());
      robot_.set_wheel_speeds(cmd.x(), cmd.y());
    }
    robot_.set_slip(slip_at(t));
    if (options_.floor_friction) {
      // Friction under each wheel, half a track width to either side of the body origin.
      const BodyState& b = robot_.body();
      const double half = 0.5 * options_.robot.track_width_m;
      const double lx = -std::sin(b.yaw_rad) * half, ly = std::cos(b.yaw_rad) * half;
      robot_.set_friction(options_.floor_friction(b.x_m + lx, b.y_m + ly),
                          options_.floor_friction(b.x_m - lx, b.y_m - ly));
    } else {
      robot_.set_friction(kDefaultFriction, kDefaultFriction);
    }
    robot_.step(dt);
    update_pose_3d();
    ++step_;
    track_traction_slip(time_s());

    // The IMU's true motion by finite differences of its pose: exact angle increments, and the
    // specific force R_imu_world (a + g_up) with a from the second difference of its position.
    const Eigen::Isometry3d T_world_imu = T_world_body_ * options_.T_body_imu;
    const Eigen::Vector3d p = T_world_imu.translation();
    const Eigen::Matrix3d R = T_world_imu.linear();
    const Eigen::Vector3d v = (p - p_imu_prev_) / dt;
    const Eigen::Vector3d a = (v - v_imu_prev_) / dt;
    imu_angle_sum_ += slam::geometry::SO3::from_matrix(R_world_imu_prev_.transpose() * R).log();
    imu_force_sum_ += R.transpose() * (a + g_up) * dt;
    imu_sum_dt_ += dt;
    p_imu_prev_ = p;
    v_imu_prev_ = v;
    R_world_imu_prev_ = R;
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
  using Wheel = api::SlipInterval::Wheel;
  std::vector<api::SlipInterval> out;
  for (const auto& e : options_.slip_events) {
    if (e.t_start_s > time_s()) continue;  // not reached yet
    const bool l = e.slip.left != 0.0, r = e.slip.right != 0.0;
    out.push_back({stamp(e.t_start_s), stamp(std::min(e.t_end_s, time_s())),
                   l && r ? Wheel::kBoth : (l ? Wheel::kLeft : Wheel::kRight)});
  }
  std::vector<api::SlipInterval> traction = traction_slips_;
  const double now = time_s();
  if (slip_open_left_ >= 0.0) traction.push_back({stamp(slip_open_left_), stamp(now), Wheel::kLeft});
  if (slip_open_right_ >= 0.0) traction.push_back({stamp(slip_open_right_), stamp(now), Wheel::kRight});
  // When a forced slip ends, the wheel takes a few milliseconds to regain grip: that tail belongs
  // to the event, not to a slip of its own.
  constexpr double kTail_s = 0.1;
  for (const auto& t : traction) {
    bool merged = false;
    for (auto& e : out) {
      const bool same_wheel = e.wheel == Wheel::kBoth || e.wheel == t.wheel;
      const double gap = api::seconds_between(t.t_start, e.t_end);  // < 0: starts inside it
      if (same_wheel && t.t_start >= e.t_start && gap < kTail_s) {
        e.t_end = std::max(e.t_end, t.t_end);
        merged = true;
        break;
      }
    }
    if (!merged) out.push_back(t);
  }
  // Both wheels losing grip together (braking or accelerating straight) is one slip of both.
  std::vector<api::SlipInterval> combined;
  for (const auto& a : out) {
    if (a.wheel != Wheel::kLeft) {
      if (a.wheel == Wheel::kBoth || std::none_of(out.begin(), out.end(), [&](const api::SlipInterval& b) {
            return b.wheel == Wheel::kLeft && b.t_start < a.t_end && a.t_start < b.t_end;
          })) {
        combined.push_back(a);
      }
      continue;
    }
    api::SlipInterval merged = a;
    for (const auto& b : out) {
      if (b.wheel == Wheel::kRight && b.t_start < a.t_end && a.t_start < b.t_end) {
        merged = {std::min(a.t_start, b.t_start), std::max(a.t_end, b.t_end), Wheel::kBoth};
      }
    }
    combined.push_back(merged);
  }
  out = std::move(combined);
  std::sort(out.begin(), out.end(),
            [](const api::SlipInterval& a, const api::SlipInterval& b) { return a.t_start < b.t_start; });
  return out;
}

}  // namespace sim
