#pragma once
/// @file
/// IMU preintegration on the manifold between two frames (Forster et al., "On-Manifold
/// Preintegration for Real-Time Visual-Inertial Odometry", T-RO 2017): the rotation, velocity
/// and position deltas in the first frame's IMU frame, their 9x9 covariance extended to 15x15 by
/// the bias random walks, and the first-order Jacobians that correct the deltas for a small
/// change of the bias estimate without integrating again.
///
/// Conventions: R is R_world_imu; the accelerometer measures R^T (a_world - g_world) + b_a + n_a;
/// the gyro w + b_g + n_g. Each step between two readings uses one reading (w, a) (see
/// ImuOptions::interval_mean_readings) and Forster's update, with the acceleration rotated by the
/// step's mid-point rotation dR_k Exp(w dt / 2), which is exact to second order when the reading is
/// an interval mean or a mid-point mean. Error-state order: (dphi, dv, dp, dbg, dba); rotation
/// errors are right perturbations, dR_true = dR * Exp(dphi).

#include <Eigen/Core>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "api/time.hpp"
#include "slam/geometry/so3.hpp"

namespace slam::vio {

using Matrix15d = Eigen::Matrix<double, 15, 15>;
using Matrix9d = Eigen::Matrix<double, 9, 9>;

/// How readings are integrated, and the IMU noise (continuous densities, as api::ImuNoise).
struct ImuOptions {
  /// true: a reading is the mean over the interval that ends at its stamp (the simulator's IMU,
  /// MEMS parts with internal averaging): the step (t_k, t_k+1] uses reading k+1. false: readings
  /// are instantaneous and a step uses the mean of both ends. (default: false)
  bool interval_mean_readings = false;
  double gyro_noise_density = 1.7e-4;   ///< rad/s/sqrt(Hz)
  double accel_noise_density = 2.0e-3;  ///< m/s^2/sqrt(Hz)
  double gyro_random_walk = 2.0e-5;     ///< rad/s^2/sqrt(Hz)
  double accel_random_walk = 3.0e-3;    ///< m/s^3/sqrt(Hz)
  /// Noise densities are multiplied by this (unmodelled vibration, timing). (default: 1)
  double inflation = 1.0;
  static ImuOptions from_calibration(const api::ImuNoise& noise);
};

class ImuPreintegration {
 public:
  /// Starts an empty preintegration at `t0` with the bias estimate it linearizes about.
  ImuPreintegration(api::Time t0, const Eigen::Vector3d& gyro_bias_radps,
                    const Eigen::Vector3d& accel_bias_mps2, const ImuOptions& noise);

  /// Adds the reading at `imu.t` (> the last one's; older samples are ignored and counted).
  /// The first call after construction must be at or after t0; a reading before t0 only
  /// serves as the start value (see set_start_reading).
  void add(const api::ImuSample& imu);
  /// The reading valid at t0 (interpolated by the caller); without it, the first add()'s
  /// reading is held from t0.
  void set_start_reading(const Eigen::Vector3d& gyro_radps, const Eigen::Vector3d& accel_mps2);
  /// Integrates up to `t` holding the last reading (closes the interval at a frame's stamp).
  void integrate_to(api::Time t);
  /// Appends another preintegration that starts where this one ends (merging two intervals
  /// when a frame between them leaves the window). It is re-integrated from its raw samples.
  void append(const ImuPreintegration& next);
  /// Integrates again from the raw samples about a new bias estimate.
  void repropagate(const Eigen::Vector3d& gyro_bias_radps, const Eigen::Vector3d& accel_bias_mps2);

  api::Time t0() const { return t0_; }
  api::Time t1() const { return t1_; }
  double dt_s() const { return dt_; }
  /// The mean gyro reading over [t0, t1], bias included (rad/s); zero before any interval.
  Eigen::Vector3d mean_gyro_radps() const { return dt_ > 0.0 ? Eigen::Vector3d(gyro_sum_ / dt_) : Eigen::Vector3d::Zero(); }
  const geometry::SO3& delta_R() const { return dR_; }
  const Eigen::Vector3d& delta_v() const { return dv_; }
  const Eigen::Vector3d& delta_p() const { return dp_; }
  /// Covariance of (dphi, dv, dp, dbg, dba) (bias blocks: the random walk over dt).
  const Matrix15d& covariance() const { return cov_; }
  const Eigen::Vector3d& gyro_bias_radps() const { return bg_; }
  const Eigen::Vector3d& accel_bias_mps2() const { return ba_; }
  const Eigen::Matrix3d& dR_dbg() const { return dR_dbg_; }
  const Eigen::Matrix3d& dv_dbg() const { return dv_dbg_; }
  const Eigen::Matrix3d& dv_dba() const { return dv_dba_; }
  const Eigen::Matrix3d& dp_dbg() const { return dp_dbg_; }
  const Eigen::Matrix3d& dp_dba() const { return dp_dba_; }
  /// Largest gap between consecutive readings (s).
  double max_gap_s() const { return max_gap_s_; }
  std::size_t rejected_samples() const { return rejected_; }
  std::size_t samples() const { return raw_.size(); }

  /// The deltas corrected to first order for the biases (bg, ba).
  geometry::SO3 corrected_delta_R(const Eigen::Vector3d& bg) const;
  Eigen::Vector3d corrected_delta_v(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) const;
  Eigen::Vector3d corrected_delta_p(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) const;

  /// Predicts the state at t1 from the state at t0 (world gravity g_world, m/s^2).
  void predict(const geometry::SO3& R0, const Eigen::Vector3d& p0, const Eigen::Vector3d& v0,
               const Eigen::Vector3d& g_world, geometry::SO3* R1, Eigen::Vector3d* p1,
               Eigen::Vector3d* v1) const;

 private:
  struct Reading {
    api::Time t;
    Eigen::Vector3d gyro, accel;
  };
  void reset_state();
  void step(double dt, const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel);

  ImuOptions noise_;
  api::Time t0_, t1_;
  double dt_ = 0.0;
  Eigen::Vector3d gyro_sum_ = Eigen::Vector3d::Zero();  // integral of the readings as stepped
  Eigen::Vector3d bg_, ba_;
  std::vector<Reading> raw_;  // [0]: the reading held from t0; the last: up to t1
  geometry::SO3 dR_;
  Eigen::Vector3d dv_ = Eigen::Vector3d::Zero(), dp_ = Eigen::Vector3d::Zero();
  Matrix15d cov_ = Matrix15d::Zero();
  Eigen::Matrix3d dR_dbg_ = Eigen::Matrix3d::Zero(), dv_dbg_ = Eigen::Matrix3d::Zero(),
                  dv_dba_ = Eigen::Matrix3d::Zero(), dp_dbg_ = Eigen::Matrix3d::Zero(),
                  dp_dba_ = Eigen::Matrix3d::Zero();
  double max_gap_s_ = 0.0;
  std::size_t rejected_ = 0;
};

}  // namespace slam::vio
