#pragma once
/// @file
/// Encoder preprocessing of the IMS-VSLAM pipeline (paper section 3.2, Eq. 9, first part): from
/// two consecutive wheel samples, the body's forward speed and yaw rate by differential-drive
/// kinematics, and the velocity of the IMU expressed in the IMU frame through the extrinsics
/// T_body_imu. Wheel-angle wrap-around and jumps (a physically impossible wheel rate) are
/// detected and reported in the status instead of being turned into motion.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>

#include "api/calibration.hpp"
#include "api/samples.hpp"

namespace slam::odometry {

struct EncoderTwistOptions {
  double wheel_radius_m = 0.0825;  ///< wheel radius (m)
  double track_width_m = 0.40;     ///< distance between the wheel contact points (m)
  /// Pose of the IMU in the body frame (body: x forward, y left, z up, origin midway between the
  /// wheel contact points, the "encoder frame" of the paper).
  Eigen::Isometry3d T_body_imu = Eigen::Isometry3d::Identity();
  /// A wheel rate above this is physically impossible: the sample pair is a jump (a glitch, a
  /// counter reset) and is reported, not integrated (rad/s). (default: 60, ~5 m/s at r = 0.0825)
  double max_wheel_rate_radps = 60.0;
  /// When > 0, the encoder's angle counter wraps with this period (rad), e.g. 2 pi * 65536 /
  /// ticks_per_rev for a 16-bit tick counter: a step of about -period (or +period) between two
  /// samples is unwrapped and reported as kWrapped. 0: no wrap expected, such a step is a jump.
  /// (default: 0)
  double wrap_period_rad = 0.0;
  /// Sample pairs further apart than this are a gap: the mean rate over it is reported with
  /// status kGap (s). (default: 0.5)
  double max_dt_s = 0.5;

  /// Radius, track width and T_body_imu from a calibration; the rest at its default.
  static EncoderTwistOptions from_calibration(const api::Calibration& calibration);
};

/// What became of one pair of wheel samples.
enum class EncoderStatus : std::uint8_t {
  kOk,            ///< a usable twist
  kWrapped,       ///< a counter wrap-around was unwrapped (wrap_period_rad); the twist is usable
  kGap,           ///< the samples are more than max_dt_s apart; the twist is a mean over the gap
  kJump,          ///< an impossible wheel rate: the pair is not usable (twist left at zero)
  kBadTimestamp,  ///< the stamp does not increase: not usable (twist left at zero)
};
const char* to_string(EncoderStatus status);
/// True for kOk, kWrapped and kGap.
inline bool usable(EncoderStatus s) {
  return s == EncoderStatus::kOk || s == EncoderStatus::kWrapped || s == EncoderStatus::kGap;
}

/// Body and IMU motion over one wheel sample interval, constant over the interval.
struct EncoderTwist {
  api::Time t_from;  ///< stamp of the earlier wheel sample
  api::Time t_to;    ///< stamp of the later wheel sample
  double dt_s = 0.0;
  EncoderStatus status = EncoderStatus::kOk;
  double left_rate_radps = 0.0;   ///< left wheel rotation rate (rad/s)
  double right_rate_radps = 0.0;  ///< right wheel rotation rate (rad/s)
  double v_mps = 0.0;             ///< body forward speed r (w_l + w_r) / 2 (m/s)
  double omega_radps = 0.0;       ///< body yaw rate r (w_r - w_l) / track (rad/s)
  /// Velocity of the IMU's origin expressed in the IMU frame (m/s): R_imu_body (v_body +
  /// omega_body x p_body_imu), with v_body = (v, 0, 0) and omega_body = (0, 0, omega).
  Eigen::Vector3d v_imu_mps = Eigen::Vector3d::Zero();
  /// The body's angular velocity (0, 0, omega) expressed in the IMU frame (rad/s).
  Eigen::Vector3d omega_imu_radps = Eigen::Vector3d::Zero();
};

/// Differential-drive kinematics between two consecutive wheel samples (see EncoderTwist and
/// EncoderStatus). Never throws; bad pairs are reported in the status.
EncoderTwist encoder_twist(const api::WheelSample& previous, const api::WheelSample& current,
                           const EncoderTwistOptions& options);

}  // namespace slam::odometry
