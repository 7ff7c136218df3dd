#include "slam/odometry/slip_detector.hpp"

#include <cmath>
#include <stdexcept>
#include <utility>

namespace slam::odometry {

namespace {
// Gyro samples kept at most while no wheel sample consumes them (~20 s at 200 Hz).
constexpr std::size_t kMaxGyroSamples = 4096;
}  // namespace

SlipDetectorOptions SlipDetectorOptions::from_calibration(const api::Calibration& calibration) {
  SlipDetectorOptions o;
  o.encoder = EncoderTwistOptions::from_calibration(calibration);
  return o;
}

SlipDetector::SlipDetector(const SlipDetectorOptions& options, UpdateCallback on_update)
    : options_(options), on_update_(std::move(on_update)) {
  if (!(options.encoder.wheel_radius_m > 0.0) || !(options.encoder.track_width_m > 0.0)) {
    throw std::invalid_argument("slip detector: wheel radius and track width must be > 0");
  }
  if (!(options.beta_radps > 0.0)) throw std::invalid_argument("slip detector: beta must be > 0");
  if (!(options.window_s > 0.0)) throw std::invalid_argument("slip detector: window must be > 0");
  if (!(options.agree_ratio > 0.0 && options.agree_ratio <= 1.0)) {
    throw std::invalid_argument("slip detector: agree_ratio must be in (0, 1]");
  }
  if (!(options.chi_per_s >= 0.0) || !(options.recovery_per_s >= 0.0)) {
    throw std::invalid_argument("slip detector: chi and the recovery rate must be >= 0");
  }
  R_body_imu_ = options.encoder.T_body_imu.linear();
}

void SlipDetector::set_gyro_bias(const Eigen::Vector3d& bias_imu_radps) {
  given_bias_z_ = (R_body_imu_ * bias_imu_radps).z();
}

double SlipDetector::gyro_bias_z_radps() const {
  if (given_bias_z_) return *given_bias_z_;
  return bias_count_ > 0 ? bias_sum_ / static_cast<double>(bias_count_) : 0.0;
}

void SlipDetector::push(const api::ImuSample& imu) {
  if (!gyro_.empty() && imu.t <= gyro_.back().t) return;  // stale or repeated sample
  if (!imu.gyro_radps.allFinite()) return;
  gyro_.push_back({imu.t, (R_body_imu_ * imu.gyro_radps).z()});
  while (gyro_.size() > kMaxGyroSamples) gyro_.pop_front();
  evaluate_ready(false);
}

void SlipDetector::push(const api::WheelSample& wheels) {
  if (!last_wheels_) {
    last_wheels_ = wheels;
    return;
  }
  const EncoderTwist tw = encoder_twist(*last_wheels_, wheels, options_.encoder);
  // A stamp that does not increase is skipped; after a jump the new angles are the new base.
  if (tw.status != EncoderStatus::kBadTimestamp) last_wheels_ = wheels;
  pending_.push_back(tw);
  evaluate_ready(false);
}

void SlipDetector::finish() {
  evaluate_ready(true);
  if (open_) {
    open_->t_end = state_.t;
    open_->wheel = open_wheel();
    events_.push_back(*open_);
    open_.reset();
    state_.slipping = false;
  }
}

void SlipDetector::evaluate_ready(bool force) {
  while (!pending_.empty()) {
    const EncoderTwist& tw = pending_.front();
    const bool ready = force || !usable(tw.status) ||
                       (!gyro_.empty() && gyro_.back().t >= tw.t_to) ||
                       (last_wheels_ && api::seconds_between(last_wheels_->t, tw.t_to) >
                                            options_.max_gyro_wait_s);
    if (!ready) break;
    const EncoderTwist twist = tw;
    pending_.pop_front();
    evaluate(twist);
  }
}

std::optional<double> SlipDetector::gyro_mean(api::Time from, api::Time to) const {
  // Each gyro sample stands for the rate over the interval that ends at its stamp.
  double integral = 0.0, covered = 0.0;
  for (std::size_t k = 1; k < gyro_.size(); ++k) {
    if (gyro_[k - 1].t >= to) break;
    const api::Time a = std::max(gyro_[k - 1].t, from);
    const api::Time b = std::min(gyro_[k].t, to);
    if (b > a) {
      const double dt = api::seconds_between(b, a);
      integral += gyro_[k].rate_z * dt;
      covered += dt;
    }
  }
  const double span = api::seconds_between(to, from);
  if (!(span > 0.0) || covered < 0.5 * span) return std::nullopt;
  return integral / covered;
}

api::SlipInterval::Wheel SlipDetector::open_wheel() const {
  // A wheel that spins (its encoder over-reads) pulls the encoder yaw rate toward its own side:
  // left spinning forward -> encoder yaw rate below the gyro's. Driving backward flips the sign.
  if (votes_left_ > 2.0 * votes_right_ && votes_left_ > 0.0) return api::SlipInterval::Wheel::kLeft;
  if (votes_right_ > 2.0 * votes_left_ && votes_right_ > 0.0) {
    return api::SlipInterval::Wheel::kRight;
  }
  return api::SlipInterval::Wheel::kBoth;
}

std::optional<SlipEvent> SlipDetector::open_event() const {
  if (!open_) return std::nullopt;
  SlipEvent e = *open_;
  e.t_end = state_.t;
  e.wheel = open_wheel();
  return e;
}

void SlipDetector::evaluate(const EncoderTwist& tw) {
  SlipUpdate u;
  u.t = tw.t_to;
  u.twist = tw;
  u.phi = state_.phi;
  u.slipping = open_.has_value();
  if (!usable(tw.status)) {
    // Not motion: phi and the slip state are held, the window restarts after the glitch.
    window_.clear();
    if (tw.status != EncoderStatus::kBadTimestamp) state_ = u;
    if (on_update_) on_update_(u);
    return;
  }

  // Gyro bias at rest (wheels still over the whole interval), unless the estimator gives one.
  const bool still = std::abs(tw.left_rate_radps) < options_.still_wheel_rate_radps &&
                     std::abs(tw.right_rate_radps) < options_.still_wheel_rate_radps;
  if (still && !given_bias_z_) {
    for (std::size_t k = 1; k < gyro_.size(); ++k) {
      if (gyro_[k].t > tw.t_from && gyro_[k].t <= tw.t_to && gyro_[k - 1].t >= tw.t_from) {
        bias_sum_ += gyro_[k].rate_z;
        ++bias_count_;
      }
    }
  }

  // The window: the latest usable intervals covering window_s.
  window_.push_back(tw);
  while (window_.size() > 1 &&
         api::seconds_between(tw.t_to, window_[1].t_from) >= options_.window_s) {
    window_.pop_front();
  }
  double yaw = 0.0, span = 0.0;
  for (const EncoderTwist& w : window_) {
    yaw += w.omega_radps * w.dt_s;
    span += w.dt_s;
  }
  const api::Time from = window_.front().t_from;
  u.encoder_yaw_rate_radps = span > 0.0 ? yaw / span : 0.0;
  const std::optional<double> gyro = gyro_mean(from, tw.t_to);
  u.gyro_available = gyro.has_value();

  // Gyro samples before the next window's earliest possible start are no longer needed.
  while (gyro_.size() >= 2 && gyro_[1].t <= from) gyro_.pop_front();

  if (u.gyro_available) {
    u.gyro_yaw_rate_radps = *gyro - gyro_bias_z_radps();
    u.yaw_rate_diff_radps = u.encoder_yaw_rate_radps - u.gyro_yaw_rate_radps;
    const double abs_diff = std::abs(u.yaw_rate_diff_radps);
    const double agree = options_.agree_ratio * options_.beta_radps;
    // phi_k (Eq. 9): falls at chi while the encoder disagrees beyond beta, recovers once the
    // two agree again, holds in the hysteresis band between.
    if (abs_diff > options_.beta_radps) {
      u.phi = std::max(0.0, u.phi - options_.chi_per_s * tw.dt_s);
    } else if (abs_diff < agree) {
      u.phi = std::min(1.0, u.phi + options_.recovery_per_s * tw.dt_s);
    }

    if (!open_ && abs_diff > options_.beta_radps) {
      open_ = SlipEvent{};
      open_->t_start = tw.t_to;
      open_->t_end = tw.t_to;
      open_->peak_yaw_rate_diff_radps = u.yaw_rate_diff_radps;
      votes_left_ = votes_right_ = 0.0;
      agree_since_.reset();
      u.slip_started = true;
    }
    if (open_) {
      open_->t_end = tw.t_to;
      if (abs_diff > std::abs(open_->peak_yaw_rate_diff_radps)) {
        open_->peak_yaw_rate_diff_radps = u.yaw_rate_diff_radps;
      }
      if (abs_diff > options_.beta_radps && std::abs(tw.v_mps) >= options_.min_speed_for_wheel_mps) {
        const double signed_diff = u.yaw_rate_diff_radps * (tw.v_mps > 0.0 ? 1.0 : -1.0);
        (signed_diff < 0.0 ? votes_left_ : votes_right_) += abs_diff;
      }
      if (abs_diff < agree) {
        if (!agree_since_) agree_since_ = tw.t_to;
        if (api::seconds_between(tw.t_to, *agree_since_) >= options_.recovery_hold_s) {
          open_->t_end = *agree_since_;
          open_->wheel = open_wheel();
          events_.push_back(*open_);
          open_.reset();
          agree_since_.reset();
          u.slip_ended = true;
        }
      } else {
        agree_since_.reset();
      }
    }
  }
  u.slipping = open_.has_value();
  state_ = u;
  if (on_update_) on_update_(u);
}

}  // namespace slam::odometry
