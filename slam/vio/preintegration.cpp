#include "slam/vio/preintegration.hpp"

#include <cmath>

namespace slam::vio {

using geometry::hat;
using geometry::SO3;

ImuOptions ImuOptions::from_calibration(const api::ImuNoise& noise) {
  ImuOptions o;
  o.gyro_noise_density = noise.gyro_noise_density;
  o.accel_noise_density = noise.accel_noise_density;
  o.gyro_random_walk = noise.gyro_random_walk;
  o.accel_random_walk = noise.accel_random_walk;
  return o;
}

ImuPreintegration::ImuPreintegration(api::Time t0, const Eigen::Vector3d& gyro_bias_radps,
                                     const Eigen::Vector3d& accel_bias_mps2, const ImuOptions& noise)
    : noise_(noise), t0_(t0), t1_(t0), bg_(gyro_bias_radps), ba_(accel_bias_mps2) {
  reset_state();
}

void ImuPreintegration::reset_state() {
  dt_ = 0.0;
  gyro_sum_.setZero();
  dR_ = SO3();
  dv_.setZero();
  dp_.setZero();
  cov_.setZero();
  dR_dbg_.setZero();
  dv_dbg_.setZero();
  dv_dba_.setZero();
  dp_dbg_.setZero();
  dp_dba_.setZero();
  max_gap_s_ = 0.0;
}

void ImuPreintegration::set_start_reading(const Eigen::Vector3d& gyro_radps, const Eigen::Vector3d& accel_mps2) {
  if (raw_.empty()) {
    raw_.push_back({t0_, gyro_radps, accel_mps2});
  } else {
    raw_.front().gyro = gyro_radps;
    raw_.front().accel = accel_mps2;
    repropagate(bg_, ba_);
  }
}

void ImuPreintegration::add(const api::ImuSample& imu) {
  if (raw_.empty()) {
    raw_.push_back({t0_, imu.gyro_radps, imu.accel_mps2});
    if (imu.t <= t0_) return;
  }
  if (imu.t <= raw_.back().t) {
    ++rejected_;
    return;
  }
  const Reading& last = raw_.back();
  const double dt = api::seconds_between(imu.t, last.t);
  if (noise_.interval_mean_readings) step(dt, imu.gyro_radps, imu.accel_mps2);
  else step(dt, 0.5 * (last.gyro + imu.gyro_radps), 0.5 * (last.accel + imu.accel_mps2));
  raw_.push_back({imu.t, imu.gyro_radps, imu.accel_mps2});
  t1_ = imu.t;
}

void ImuPreintegration::integrate_to(api::Time t) {
  if (raw_.empty() || t <= raw_.back().t) return;
  api::ImuSample s;
  s.t = t;
  s.gyro_radps = raw_.back().gyro;
  s.accel_mps2 = raw_.back().accel;
  add(s);
}

void ImuPreintegration::append(const ImuPreintegration& next) {
  for (std::size_t i = 1; i < next.raw_.size(); ++i) {
    api::ImuSample s;
    s.t = next.raw_[i].t;
    s.gyro_radps = next.raw_[i].gyro;
    s.accel_mps2 = next.raw_[i].accel;
    add(s);
  }
}

void ImuPreintegration::repropagate(const Eigen::Vector3d& gyro_bias_radps, const Eigen::Vector3d& accel_bias_mps2) {
  bg_ = gyro_bias_radps;
  ba_ = accel_bias_mps2;
  reset_state();
  for (std::size_t i = 1; i < raw_.size(); ++i) {
    const double dt = api::seconds_between(raw_[i].t, raw_[i - 1].t);
    if (noise_.interval_mean_readings) step(dt, raw_[i].gyro, raw_[i].accel);
    else step(dt, 0.5 * (raw_[i - 1].gyro + raw_[i].gyro), 0.5 * (raw_[i - 1].accel + raw_[i].accel));
  }
}

void ImuPreintegration::step(double dt, const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel) {
  if (!(dt > 0.0)) return;
  max_gap_s_ = std::max(max_gap_s_, dt);
  const Eigen::Vector3d w = gyro - bg_;
  const Eigen::Vector3d a = accel - ba_;
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d E_step = SO3::exp(w * dt).matrix();
  const Eigen::Matrix3d E_half = SO3::exp(0.5 * w * dt).matrix();
  const Eigen::Matrix3d Rm = dR_.matrix() * E_half;  // mid-step rotation
  const Eigen::Matrix3d Rm_a_hat = Rm * hat(a);
  const Eigen::Matrix3d Jr = SO3::right_jacobian(w * dt);
  const Eigen::Matrix3d Jr_half = SO3::right_jacobian(0.5 * w * dt);
  const double dt2 = dt * dt;

  // Bias Jacobians (Forster, appendix B, with the mid-step rotation); they use the deltas before
  // this step. dRm/dbg: the mid-step rotation's right-perturbation Jacobian.
  const Eigen::Matrix3d dRm_dbg = E_half.transpose() * dR_dbg_ - 0.5 * dt * Jr_half;
  dp_dba_ += dv_dba_ * dt - 0.5 * Rm * dt2;
  dp_dbg_ += dv_dbg_ * dt - 0.5 * Rm_a_hat * dRm_dbg * dt2;
  dv_dba_ -= Rm * dt;
  dv_dbg_ -= Rm_a_hat * dRm_dbg * dt;
  dR_dbg_ = E_step.transpose() * dR_dbg_ - Jr * dt;

  // Covariance of (dphi, dv, dp) with white noise (n_g, n_a).
  Matrix9d A = Matrix9d::Identity();
  A.block<3, 3>(0, 0) = E_step.transpose();
  A.block<3, 3>(3, 0) = -Rm_a_hat * E_half.transpose() * dt;
  A.block<3, 3>(6, 0) = -0.5 * Rm_a_hat * E_half.transpose() * dt2;
  A.block<3, 3>(6, 3) = I * dt;
  Eigen::Matrix<double, 9, 6> B = Eigen::Matrix<double, 9, 6>::Zero();
  B.block<3, 3>(0, 0) = Jr * dt;
  B.block<3, 3>(3, 0) = 0.5 * Rm_a_hat * Jr_half * dt2;
  B.block<3, 3>(6, 0) = 0.25 * Rm_a_hat * Jr_half * dt2 * dt;
  B.block<3, 3>(3, 3) = Rm * dt;
  B.block<3, 3>(6, 3) = 0.5 * Rm * dt2;
  const double sg = noise_.gyro_noise_density * noise_.inflation;
  const double sa = noise_.accel_noise_density * noise_.inflation;
  Eigen::Matrix<double, 6, 6> Q = Eigen::Matrix<double, 6, 6>::Zero();
  Q.block<3, 3>(0, 0) = I * (sg * sg / dt);
  Q.block<3, 3>(3, 3) = I * (sa * sa / dt);
  const Matrix9d P = cov_.topLeftCorner<9, 9>();
  cov_.topLeftCorner<9, 9>() = A * P * A.transpose() + B * Q * B.transpose();
  const double wg = noise_.gyro_random_walk * noise_.inflation;
  const double wa = noise_.accel_random_walk * noise_.inflation;
  cov_.block<3, 3>(9, 9) += I * (wg * wg * dt);
  cov_.block<3, 3>(12, 12) += I * (wa * wa * dt);

  // The deltas.
  dp_ += dv_ * dt + 0.5 * Rm * a * dt2;
  dv_ += Rm * a * dt;
  dR_ = dR_ * SO3::exp(w * dt);
  gyro_sum_ += gyro * dt;
  dt_ += dt;
}

SO3 ImuPreintegration::corrected_delta_R(const Eigen::Vector3d& bg) const {
  return dR_ * SO3::exp(dR_dbg_ * (bg - bg_));
}

Eigen::Vector3d ImuPreintegration::corrected_delta_v(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) const {
  return dv_ + dv_dbg_ * (bg - bg_) + dv_dba_ * (ba - ba_);
}

Eigen::Vector3d ImuPreintegration::corrected_delta_p(const Eigen::Vector3d& bg, const Eigen::Vector3d& ba) const {
  return dp_ + dp_dbg_ * (bg - bg_) + dp_dba_ * (ba - ba_);
}

void ImuPreintegration::predict(const SO3& R0, const Eigen::Vector3d& p0, const Eigen::Vector3d& v0,
                                const Eigen::Vector3d& g_world, SO3* R1, Eigen::Vector3d* p1,
                                Eigen::Vector3d* v1) const {
  *R1 = R0 * dR_;
  *v1 = v0 + g_world * dt_ + R0 * dv_;
  *p1 = p0 + v0 * dt_ + 0.5 * g_world * dt_ * dt_ + R0 * dp_;
}

}  // namespace slam::vio
