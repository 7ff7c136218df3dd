#pragma once
// Internal: the pieces of the moving-start V-IMU-E initialization (issue 7 item 4; docs/ims.md,
// "Initialization"), VINS-Mono style with the wheel encoders as the metric anchor:
//  1. relative_rotation: the rotation between two frames from their common KLT tracks
//     (essential matrix with RANSAC for the inliers and the cheirality, then the pose refined on
//     the Sampson error from the gyro's rotation), refused without enough translation parallax;
//  2. solve_gyro_bias: the gyro bias by Gauss-Newton on sum ||Log(dR_ij(bg)^T R_ij_visual)||^2
//     through the preintegration's first-order Jacobian dR/dbg (VINS solveGyroscopeBias);
//  3. align_velocity_gravity: per-frame velocities and the gravity direction by linear least
//     squares on the preintegrated velocity deltas, the encoder velocities as measurements, with
//     an encoder scale factor estimated as a consistency check.
// Pure functions of their inputs: the Estimator keeps the frame buffer.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "slam/geometry/so3.hpp"
#include "slam/vio/preintegration.hpp"

namespace slam::vio::internal {

struct FeatureObservation;

/// The rotation between two frames from their common tracks.
struct VisualRotation {
  bool ok = false;
  geometry::SO3 R_ca_cb;  ///< camera b's orientation in camera a's frame
  Eigen::Vector3d t_dir_ca = Eigen::Vector3d::Zero();  ///< camera b's centre in camera a, unit
  int common = 0;                                      ///< tracks seen in both frames
  int inliers = 0;           ///< essential-matrix inliers in front of both cameras
  double parallax_px = 0.0;  ///< mean track motion once the rotation is taken out (px)
  const char* why = "";      ///< why it was refused ("" when ok)
};

struct VisualRotationOptions {
  double focal_px = 615.0;           ///< to convert the thresholds to normalized coordinates
  double ransac_threshold_px = 1.0;  ///< essential-matrix RANSAC threshold (px)
  double min_parallax_px = 20.0;     ///< rotation-compensated mean parallax needed (px)
  int min_inliers = 25;              ///< inliers needed
};

/// `R_ca_cb_prior`: the rotation from the gyro, used to measure the translation parallax (the
/// motion that remains once the rotation is taken out); the essential matrix is refused below
/// `min_parallax_px` (pure rotation or standing still: the translation is undefined and the
/// rotation from E is not reliable). Tracks are matched by id; xy are undistorted normalized
/// coordinates.
VisualRotation relative_rotation(const std::vector<FeatureObservation>& a,
                                 const std::vector<FeatureObservation>& b,
                                 const geometry::SO3& R_ca_cb_prior,
                                 const VisualRotationOptions& options);

/// Refines the relative pose (x_b = R_b_a x_a + t_b, |t_b| = 1) of two sets of matched rays
/// (normalized coordinates, z = 1) from the rotation *R_b_a by Levenberg-Marquardt on the
/// Sampson error with a Huber loss at `huber` (normalized units); the translation starts from
/// the least-squares one for that rotation, with the sign of *t_b. False with fewer than 8 rays.
bool refine_relative_pose(const std::vector<Eigen::Vector3d>& xa,
                          const std::vector<Eigen::Vector3d>& xb, double huber,
                          geometry::SO3* R_b_a, Eigen::Vector3d* t_b);

/// A frame pair for the gyro bias: the IMU preintegration from frame i to frame j and the
/// rotation the camera saw, both in the IMU frame (R_imui_imuj).
struct RotationPair {
  const ImuPreintegration* pre = nullptr;
  geometry::SO3 R_imui_imuj_visual;
};

struct GyroBiasResult {
  bool ok = false;
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();
  double rms_residual_rad = 0.0;    ///< per-axis RMS of Log(dR(bg)^T R_visual) at the solution
  double sigma_radps = 0.0;         ///< standard deviation of the weakest bias direction
  double min_information_s2 = 0.0;  ///< smallest eigenvalue of sum J^T J (s^2)
  const char* why = "";
};

struct GyroBiasOptions {
  int iterations = 3;                  ///< Gauss-Newton iterations
  double max_rms_residual_rad = 2e-3;  ///< a worse fit is refused (outliers, bad timing)
  /// Rotation noise assumed per pair for sigma_radps, the floor under the fitted RMS (rad).
  double min_rotation_sigma_rad = 3e-4;
  double max_sigma_radps = 2e-3;  ///< a less determined bias is refused (rad/s)
};

/// Gauss-Newton from `bg0` (the bias the preintegrations are linearized about may differ; the
/// first-order correction handles it). Refused without pairs, with a residual above
/// max_rms_residual_rad, or when the bias is not determined to max_sigma_radps.
GyroBiasResult solve_gyro_bias(const std::vector<RotationPair>& pairs, const Eigen::Vector3d& bg0,
                               const GyroBiasOptions& options);

/// One buffered frame for the alignment: the preintegration from the previous buffered frame
/// (nullptr for the first) and the encoder's velocity of the IMU in the IMU frame.
struct AlignmentFrame {
  const ImuPreintegration* pre = nullptr;
  Eigen::Vector3d v_encoder_imu_mps = Eigen::Vector3d::Zero();
  double weight = 1.0;  ///< encoder weight (phi_k, or 1 with fixed weights)
};

struct AlignmentOptions {
  double gravity_mps2 = 9.81;
  double gravity_tolerance_mps2 = 0.5;  ///< | |g| - 9.81 | beyond this: refused
  Eigen::Vector3d encoder_sigma_mps = Eigen::Vector3d(0.02, 0.02, 0.02);
  double accel_bias_sigma_mps2 = 0.05;  ///< the unknown accel bias, as noise on dv (m/s^2)
  /// |encoder_scale - 1| beyond this (when checked): refused. A constant acceleration times a
  /// scale error is absorbed by a tilt of the free gravity, so only a changing acceleration
  /// (turning, speeding up and slowing down) shows the scale: the check is a coarse one.
  double max_scale_error = 0.25;
  double scale_check_sigma = 0.1;  ///< the scale is checked only when determined this well
};

struct AlignmentResult {
  bool ok = false;
  Eigen::Vector3d g_imu0 = Eigen::Vector3d::Zero();  ///< gravity in the first frame's IMU frame
  std::vector<Eigen::Vector3d> v_imu_mps;            ///< per frame, in its IMU frame
  std::vector<geometry::SO3> R_imu0_imuk;            ///< per frame, from the gyro (bias applied)
  double gravity_norm_mps2 = 0.0;                    ///< |g| fitted freely (the check)
  double encoder_scale = 1.0;        ///< the encoder's reading over the truth, fitted freely
  double encoder_scale_sigma = 0.0;  ///< its standard deviation (~1 when unobservable)
  bool scale_checked = false;        ///< sigma small enough for the check
  const char* why = "";
};

/// Unknowns: v_k (IMU frame of each frame), g in the first IMU frame and a scale s (reported
/// as encoder_scale = 1 / s). Rows: the encoder v_k = s v_enc_k (weight/sigma^2; s has a weak
/// prior 1 +- 1) and the preintegrated velocity deltas
/// R_0i^T (R_0j v_j - R_0i v_i - g dt) = dv_ij(bg) (their covariance plus the accel bias). The
/// free fit gives the checks (|g|, s when determined); the result is then solved again with s = 1
/// (the encoder is the scale anchor) and |g| set to gravity_mps2.
AlignmentResult align_velocity_gravity(const std::vector<AlignmentFrame>& frames,
                                       const Eigen::Vector3d& gyro_bias,
                                       const AlignmentOptions& options);

}  // namespace slam::vio::internal
