#pragma once
/// @file
/// The slip factor phi_k of the paper's Eq. 9 (section 3.2) and the slip events it implies.
///
/// The encoder yaw rate (differential-drive kinematics, see encoder_twist.hpp) is compared with
/// the gyro's yaw rate about the body z axis (bias-compensated), both averaged over the same short
/// window. When |difference| exceeds the threshold beta, phi drops toward 0 at rate chi; when the
/// two agree again (|difference| below the agreement threshold, lower than beta: hysteresis),
/// phi recovers toward 1 at its recovery rate. phi weights the encoder factor of the estimator.
/// A slip event starts when the difference first exceeds beta and ends when the rates have agreed
/// for recovery_hold_s. The choices where the paper is vague are documented in docs/ims.md
/// ("Front end and slip factor").

#include <Eigen/Core>
#include <deque>
#include <functional>
#include <optional>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "slam/core/system.hpp"
#include "slam/odometry/encoder_twist.hpp"

namespace slam::odometry {

struct SlipDetectorOptions {
  EncoderTwistOptions encoder;  ///< kinematics, extrinsics and jump detection
  /// beta: |encoder - gyro| yaw rate above which the encoder is not trusted (rad/s).
  /// (default: 0.12, tuned on the simulator: see docs/ims.md)
  double beta_radps = 0.12;
  /// The rates agree again below agree_ratio * beta (hysteresis). (default: 0.5)
  double agree_ratio = 0.5;
  /// chi: rate at which phi falls toward 0 while |difference| > beta (1/s). (default: 10)
  double chi_per_s = 10.0;
  /// Rate at which phi recovers toward 1 while the rates agree (1/s). (default: 2)
  double recovery_per_s = 2.0;
  /// Both yaw rates are means over this window ending at the wheel sample (s); it averages the
  /// encoder's tick quantization. (default: 0.05)
  double window_s = 0.05;
  /// A slip event ends once the rates have agreed for this long (s). (default: 0.3)
  double recovery_hold_s = 0.3;
  /// Below this forward speed the sign of the difference cannot tell the wheel: "both" (m/s).
  /// (default: 0.05)
  double min_speed_for_wheel_mps = 0.05;
  /// The wheels count as standing still below this rate; the gyro bias is then averaged, as
  /// WheelOdometry does (rad/s). (default: 0.02)
  double still_wheel_rate_radps = 0.02;
  /// Wheel intervals wait for the gyro to cover them; one older than this behind the newest wheel
  /// sample is evaluated without gyro (phi held, gyro_available false) (s). (default: 0.2)
  double max_gyro_wait_s = 0.2;

  /// Encoder options from the calibration; the rest at its default.
  static SlipDetectorOptions from_calibration(const api::Calibration& calibration);
};

/// The detector's state after one wheel interval.
struct SlipUpdate {
  api::Time t;              ///< stamp of the wheel sample that closed the interval
  EncoderTwist twist;       ///< this interval's kinematics (status: wrap, jump...)
  bool gyro_available = false;      ///< the gyro covered the window
  double encoder_yaw_rate_radps = 0.0;  ///< window mean of the encoder yaw rate
  double gyro_yaw_rate_radps = 0.0;     ///< window mean of the bias-compensated gyro yaw rate
  double yaw_rate_diff_radps = 0.0;     ///< encoder minus gyro (0 when not evaluated)
  double phi = 1.0;                     ///< the slip factor phi_k in [0, 1]
  bool slipping = false;                ///< inside a slip event
  bool slip_started = false;            ///< a slip event started at this update
  bool slip_ended = false;              ///< a slip event ended at this update
};

/// Feeds on the IMU and wheel streams (each in time order; they may interleave in any order);
/// each wheel interval is evaluated once the gyro covers it. Not thread-safe.
class SlipDetector {
 public:
  using UpdateCallback = std::function<void(const SlipUpdate&)>;
  /// Throws std::invalid_argument for a non-positive radius, track width, beta, window, or an
  /// agree_ratio outside (0, 1].
  explicit SlipDetector(const SlipDetectorOptions& options, UpdateCallback on_update = {});

  void push(const api::ImuSample& imu);
  void push(const api::WheelSample& wheels);
  /// Use this gyro bias (IMU frame, rad/s), e.g. the estimator's, from now on instead of the
  /// at-rest estimate.
  void set_gyro_bias(const Eigen::Vector3d& bias_imu_radps);
  /// Evaluates what is still pending (without gyro where it does not cover) and closes an open
  /// event at the last evaluated stamp.
  void finish();

  /// The latest update (default-constructed before the first).
  const SlipUpdate& state() const { return state_; }
  double phi() const { return state_.phi; }
  /// Closed slip events, in time order.
  const std::vector<SlipEvent>& events() const { return events_; }
  /// The event under way, if any (t_end = the latest update).
  std::optional<SlipEvent> open_event() const;
  /// The gyro bias about the body z axis in use (rad/s).
  double gyro_bias_z_radps() const;

 private:
  struct Gyro {
    api::Time t;
    double rate_z;  // body-z yaw rate, not bias-compensated
  };
  void evaluate_ready(bool force);
  void evaluate(const EncoderTwist& twist);
  api::SlipInterval::Wheel open_wheel() const;
  std::optional<double> gyro_mean(api::Time from, api::Time to) const;

  SlipDetectorOptions options_;
  UpdateCallback on_update_;
  Eigen::Matrix3d R_body_imu_;
  std::optional<api::WheelSample> last_wheels_;
  std::deque<EncoderTwist> pending_;
  std::deque<Gyro> gyro_;
  std::deque<EncoderTwist> window_;  // usable twists of the current window
  std::optional<double> given_bias_z_;
  double bias_sum_ = 0.0;
  long bias_count_ = 0;
  bool still_ = true;
  SlipUpdate state_;
  std::vector<SlipEvent> events_;
  std::optional<SlipEvent> open_;
  std::optional<api::Time> agree_since_;
  // |difference| summed over the open event's samples, by the wheel the sign points to.
  double votes_left_ = 0.0, votes_right_ = 0.0;
};

}  // namespace slam::odometry
