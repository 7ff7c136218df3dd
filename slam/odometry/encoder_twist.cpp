#include "slam/odometry/encoder_twist.hpp"

#include <cmath>

namespace slam::odometry {

EncoderTwistOptions EncoderTwistOptions::from_calibration(const api::Calibration& c) {
  EncoderTwistOptions o;
  o.wheel_radius_m = c.wheel_radius_m;
  o.track_width_m = c.track_width_m;
  o.T_body_imu = c.T_body_imu;
  return o;
}

const char* to_string(EncoderStatus status) {
  switch (status) {
    case EncoderStatus::kOk: return "ok";
    case EncoderStatus::kWrapped: return "wrapped";
    case EncoderStatus::kGap: return "gap";
    case EncoderStatus::kJump: return "jump";
    case EncoderStatus::kBadTimestamp: return "bad_timestamp";
  }
  return "?";
}

namespace {

// The angle step between two samples, unwrapped when a wrap period is known.
double step_rad(double from, double to, double wrap_period_rad, bool* wrapped) {
  double d = to - from;
  if (wrap_period_rad > 0.0 && std::abs(d) > 0.5 * wrap_period_rad) {
    d -= std::round(d / wrap_period_rad) * wrap_period_rad;
    *wrapped = true;
  }
  return d;
}

}  // namespace

EncoderTwist encoder_twist(const api::WheelSample& previous, const api::WheelSample& current,
                           const EncoderTwistOptions& options) {
  EncoderTwist tw;
  tw.t_from = previous.t;
  tw.t_to = current.t;
  tw.dt_s = api::seconds_between(current.t, previous.t);
  if (!(tw.dt_s > 0.0)) {
    tw.status = EncoderStatus::kBadTimestamp;
    tw.dt_s = 0.0;
    return tw;
  }
  bool wrapped = false;
  const double dl = step_rad(previous.left_rad, current.left_rad, options.wrap_period_rad, &wrapped);
  const double dr =
      step_rad(previous.right_rad, current.right_rad, options.wrap_period_rad, &wrapped);
  const double wl = dl / tw.dt_s;
  const double wr = dr / tw.dt_s;
  if (!std::isfinite(wl) || !std::isfinite(wr) || std::abs(wl) > options.max_wheel_rate_radps ||
      std::abs(wr) > options.max_wheel_rate_radps) {
    tw.status = EncoderStatus::kJump;
    return tw;
  }
  tw.status = wrapped ? EncoderStatus::kWrapped
                      : (tw.dt_s > options.max_dt_s ? EncoderStatus::kGap : EncoderStatus::kOk);
  tw.left_rate_radps = wl;
  tw.right_rate_radps = wr;
  tw.v_mps = 0.5 * options.wheel_radius_m * (wl + wr);
  tw.omega_radps = options.wheel_radius_m * (wr - wl) / options.track_width_m;
  // Velocity of the IMU point: v_body + omega x p_body_imu, then rotated into the IMU frame.
  const Eigen::Vector3d omega_body(0.0, 0.0, tw.omega_radps);
  const Eigen::Vector3d v_body(tw.v_mps, 0.0, 0.0);
  const Eigen::Matrix3d R_imu_body = options.T_body_imu.linear().transpose();
  tw.v_imu_mps = R_imu_body * (v_body + omega_body.cross(options.T_body_imu.translation()));
  tw.omega_imu_radps = R_imu_body * omega_body;
  return tw;
}

}  // namespace slam::odometry
