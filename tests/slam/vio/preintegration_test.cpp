// IMU preintegration: against a closed-form motion, the bias Jacobians against numeric
// differentiation, the covariance against Monte Carlo, re-propagation and appending.
#include "slam/vio/preintegration.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>
#include <vector>

#include "slam/geometry/so3.hpp"

namespace slam::vio {
namespace {

using geometry::SO3;

constexpr double kG = 9.81;
const Eigen::Vector3d kGravity(0.0, 0.0, -kG);

api::Time at(double s) { return api::Time::from_ns(static_cast<std::int64_t>(std::llround(s * 1e9))); }

// Constant body rate w (rad/s) and constant world acceleration a (m/s^2) from R0, v0, p0.
struct ClosedForm {
  SO3 R0 = SO3::exp(Eigen::Vector3d(0.1, -0.2, 0.3));
  Eigen::Vector3d w = Eigen::Vector3d(0.3, -0.2, 0.5);
  Eigen::Vector3d a = Eigen::Vector3d(0.4, -0.3, 0.2);
  Eigen::Vector3d v0 = Eigen::Vector3d(0.5, 0.1, 0.0);
  Eigen::Vector3d p0 = Eigen::Vector3d(1.0, 2.0, 0.5);

  SO3 R(double t) const { return R0 * SO3::exp(w * t); }
  Eigen::Vector3d v(double t) const { return v0 + a * t; }
  Eigen::Vector3d p(double t) const { return p0 + v0 * t + 0.5 * a * t * t; }
  // Instantaneous specific force at t.
  Eigen::Vector3d f(double t) const { return R(t).inverse() * (a - kGravity); }
  // Mean specific force over (t - dt, t]: (1/dt) int Exp(-w s) ds R^T (a - g) = Jr(w dt) ...
  Eigen::Vector3d f_mean(double t, double dt) const {
    return SO3::right_jacobian(w * dt) * (R(t - dt).inverse() * (a - kGravity));
  }
};

ImuOptions options(bool interval_mean) {
  ImuOptions o;
  o.interval_mean_readings = interval_mean;
  return o;
}

void expect_matches_closed_form(const ImuPreintegration& pre, const ClosedForm& m, double T, double tol) {
  SO3 R1;
  Eigen::Vector3d p1, v1;
  pre.predict(m.R0, m.p0, m.v0, kGravity, &R1, &p1, &v1);
  EXPECT_NEAR(pre.dt_s(), T, 1e-12);
  EXPECT_LT((R1.inverse() * m.R(T)).log().norm(), 1e-9);
  EXPECT_LT((v1 - m.v(T)).norm(), tol) << v1.transpose() << " vs " << m.v(T).transpose();
  EXPECT_LT((p1 - m.p(T)).norm(), tol) << p1.transpose() << " vs " << m.p(T).transpose();
}

TEST(Preintegration, MatchesClosedFormMotionWithIntervalMeanReadings) {
  const ClosedForm m;
  const double dt = 0.005, T = 2.0;
  const Eigen::Vector3d bg(0.01, -0.02, 0.005), ba(0.05, 0.02, -0.03);
  ImuPreintegration pre(at(0.0), bg, ba, options(true));
  for (int k = 1; k <= static_cast<int>(T / dt + 0.5); ++k) {
    const double t = k * dt;
    pre.add({at(t), m.w + bg, m.f_mean(t, dt) + ba});
  }
  expect_matches_closed_form(pre, m, T, 1e-4);
}

TEST(Preintegration, MeanGyroIsTheReadingsMeanAndSurvivesRepropagation) {
  ImuPreintegration pre(at(0.0), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), options(true));
  EXPECT_EQ(pre.mean_gyro_radps(), Eigen::Vector3d::Zero());
  // Interval-mean readings: 0.1 s of (0, 0, 0.2) then 0.3 s of (0, 0, 0.6): mean 0.5 about z.
  for (int k = 1; k <= 80; ++k) {
    const double w = k <= 20 ? 0.2 : 0.6;
    pre.add({at(k * 0.005), Eigen::Vector3d(0.0, 0.0, w), Eigen::Vector3d(0.0, 0.0, 9.81)});
  }
  EXPECT_NEAR(pre.mean_gyro_radps().z(), 0.5, 1e-12);
  EXPECT_NEAR(pre.mean_gyro_radps().head<2>().norm(), 0.0, 1e-12);
  pre.repropagate(Eigen::Vector3d(0.0, 0.0, 0.1), Eigen::Vector3d::Zero());  // the reading, not less the bias
  EXPECT_NEAR(pre.mean_gyro_radps().z(), 0.5, 1e-12);
}

TEST(Preintegration, MatchesClosedFormMotionWithInstantaneousReadings) {
  const ClosedForm m;
  const double dt = 0.005, T = 2.0;
  ImuPreintegration pre(at(0.0), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), options(false));
  for (int k = 0; k <= static_cast<int>(T / dt + 0.5); ++k) {
    const double t = k * dt;
    pre.add({at(t), m.w, m.f(t)});
  }
  expect_matches_closed_form(pre, m, T, 1e-3);
}

// A wobbly motion: readings from sines, so every Jacobian term is exercised.
std::vector<api::ImuSample> wobbly_readings(double T, double dt) {
  std::vector<api::ImuSample> out;
  for (int k = 0; k <= static_cast<int>(T / dt + 0.5); ++k) {
    const double t = k * dt;
    out.push_back({at(t), Eigen::Vector3d(0.5 * std::sin(2.0 * t), 0.3 * std::cos(3.0 * t), 0.8 + 0.2 * t),
                   Eigen::Vector3d(1.0 + std::sin(t), 0.5 * std::cos(2.0 * t), kG + 0.3 * std::sin(5.0 * t))});
  }
  return out;
}

ImuPreintegration integrate(const std::vector<api::ImuSample>& readings, const Eigen::Vector3d& bg,
                            const Eigen::Vector3d& ba, bool interval_mean = false) {
  ImuPreintegration pre(readings.front().t, bg, ba, options(interval_mean));
  for (const auto& r : readings) pre.add(r);
  return pre;
}

TEST(Preintegration, BiasJacobiansMatchNumericDifferentiation) {
  for (const bool interval_mean : {false, true}) {
    const auto readings = wobbly_readings(1.0, 0.005);
    const Eigen::Vector3d bg(0.01, -0.02, 0.03), ba(0.1, -0.05, 0.02);
    const ImuPreintegration pre = integrate(readings, bg, ba, interval_mean);
    const double h = 1e-6;
    Eigen::Matrix3d dR_dbg, dv_dbg, dp_dbg, dv_dba, dp_dba;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e = Eigen::Vector3d::Unit(k) * h;
      const ImuPreintegration gp = integrate(readings, bg + e, ba, interval_mean);
      const ImuPreintegration gm = integrate(readings, bg - e, ba, interval_mean);
      dR_dbg.col(k) = ((pre.delta_R().inverse() * gp.delta_R()).log() -
                       (pre.delta_R().inverse() * gm.delta_R()).log()) / (2 * h);
      dv_dbg.col(k) = (gp.delta_v() - gm.delta_v()) / (2 * h);
      dp_dbg.col(k) = (gp.delta_p() - gm.delta_p()) / (2 * h);
      const ImuPreintegration ap = integrate(readings, bg, ba + e, interval_mean);
      const ImuPreintegration am = integrate(readings, bg, ba - e, interval_mean);
      dv_dba.col(k) = (ap.delta_v() - am.delta_v()) / (2 * h);
      dp_dba.col(k) = (ap.delta_p() - am.delta_p()) / (2 * h);
    }
    const double tol = 1e-5;
    EXPECT_LT((dR_dbg - pre.dR_dbg()).norm(), tol * std::max(1.0, dR_dbg.norm())) << dR_dbg << "\n" << pre.dR_dbg();
    EXPECT_LT((dv_dbg - pre.dv_dbg()).norm(), tol * std::max(1.0, dv_dbg.norm())) << dv_dbg << "\n" << pre.dv_dbg();
    EXPECT_LT((dp_dbg - pre.dp_dbg()).norm(), tol * std::max(1.0, dp_dbg.norm())) << dp_dbg << "\n" << pre.dp_dbg();
    EXPECT_LT((dv_dba - pre.dv_dba()).norm(), tol * std::max(1.0, dv_dba.norm()));
    EXPECT_LT((dp_dba - pre.dp_dba()).norm(), tol * std::max(1.0, dp_dba.norm()));
  }
}

TEST(Preintegration, FirstOrderCorrectionApproximatesReintegration) {
  const auto readings = wobbly_readings(1.0, 0.005);
  const Eigen::Vector3d bg(0.0, 0.0, 0.0), ba(0.0, 0.0, 0.0);
  const Eigen::Vector3d dbg(2e-3, -1e-3, 3e-3), dba(2e-2, 1e-2, -1e-2);
  const ImuPreintegration pre = integrate(readings, bg, ba);
  const ImuPreintegration exact = integrate(readings, bg + dbg, ba + dba);
  // The correction removes the first-order change: what is left is second order.
  const double raw_v = (exact.delta_v() - pre.delta_v()).norm();
  const double corr_v = (exact.delta_v() - pre.corrected_delta_v(bg + dbg, ba + dba)).norm();
  const double raw_p = (exact.delta_p() - pre.delta_p()).norm();
  const double corr_p = (exact.delta_p() - pre.corrected_delta_p(bg + dbg, ba + dba)).norm();
  const double raw_R = (pre.delta_R().inverse() * exact.delta_R()).log().norm();
  const double corr_R = (pre.corrected_delta_R(bg + dbg).inverse() * exact.delta_R()).log().norm();
  EXPECT_LT(corr_v, 0.01 * raw_v);
  EXPECT_LT(corr_p, 0.01 * raw_p);
  EXPECT_LT(corr_R, 0.01 * raw_R);
}

TEST(Preintegration, RepropagateEqualsFreshIntegrationAndAppendEqualsOneInterval) {
  const auto readings = wobbly_readings(1.0, 0.005);
  const Eigen::Vector3d bg(0.01, 0.02, -0.01), ba(0.1, 0.0, -0.1);
  ImuPreintegration pre = integrate(readings, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  pre.repropagate(bg, ba);
  const ImuPreintegration fresh = integrate(readings, bg, ba);
  EXPECT_LT((pre.delta_p() - fresh.delta_p()).norm(), 1e-12);
  EXPECT_LT((pre.covariance() - fresh.covariance()).norm(), 1e-15);

  // Split at a sample: the first part, then the second part appended.
  const std::size_t split = readings.size() / 3;
  ImuPreintegration first(readings.front().t, bg, ba, options(false));
  for (std::size_t i = 0; i <= split; ++i) first.add(readings[i]);
  ImuPreintegration second(readings[split].t, bg, ba, options(false));
  for (std::size_t i = split; i < readings.size(); ++i) second.add(readings[i]);
  first.append(second);
  EXPECT_EQ(first.t1(), fresh.t1());
  EXPECT_LT((first.delta_p() - fresh.delta_p()).norm(), 1e-12);
  EXPECT_LT((first.delta_R().inverse() * fresh.delta_R()).log().norm(), 1e-12);
  EXPECT_LT((first.dp_dbg() - fresh.dp_dbg()).norm(), 1e-12);
}

TEST(Preintegration, RejectsOutOfOrderReadingsAndReportsGaps) {
  ImuPreintegration pre(at(0.0), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), options(false));
  pre.add({at(0.0), Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, kG)});
  pre.add({at(0.005), Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, kG)});
  pre.add({at(0.003), Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, kG)});  // backwards
  pre.add({at(0.005), Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, kG)});  // duplicate
  pre.add({at(0.105), Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, kG)});  // 0.1 s gap
  EXPECT_EQ(pre.rejected_samples(), 2u);
  EXPECT_NEAR(pre.max_gap_s(), 0.1, 1e-12);
  EXPECT_NEAR(pre.dt_s(), 0.105, 1e-12);
  // At rest the deltas integrate the specific force (gravity enters in the residual).
  EXPECT_LT((pre.delta_v() - Eigen::Vector3d(0, 0, kG * 0.105)).norm(), 1e-12);
}

// The propagated covariance of (dphi, dv, dp) against the scatter of noisy integrations.
TEST(Preintegration, CovarianceMatchesMonteCarlo) {
  const auto truth = wobbly_readings(0.5, 0.005);
  ImuOptions o = options(false);
  o.gyro_noise_density = 2e-3;
  o.accel_noise_density = 2e-2;
  const double dt = 0.005;
  ImuPreintegration ref(truth.front().t, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), o);
  for (const auto& r : truth) ref.add(r);
  // Noise per step of the mid-point scheme: the mean of two readings; draw the noise per step.
  std::mt19937 rng(42);
  std::normal_distribution<double> n01(0.0, 1.0);
  const int runs = 400;
  Eigen::Matrix<double, 9, 9> C = Eigen::Matrix<double, 9, 9>::Zero();
  for (int run = 0; run < runs; ++run) {
    ImuOptions oi = options(true);  // one reading per step, so that the noise is per step
    ImuPreintegration noisy(truth.front().t, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), oi);
    for (std::size_t i = 1; i < truth.size(); ++i) {
      api::ImuSample s;
      s.t = truth[i].t;
      s.gyro_radps = 0.5 * (truth[i - 1].gyro_radps + truth[i].gyro_radps);
      s.accel_mps2 = 0.5 * (truth[i - 1].accel_mps2 + truth[i].accel_mps2);
      for (int k = 0; k < 3; ++k) {
        s.gyro_radps[k] += o.gyro_noise_density / std::sqrt(dt) * n01(rng);
        s.accel_mps2[k] += o.accel_noise_density / std::sqrt(dt) * n01(rng);
      }
      noisy.add(s);
    }
    Eigen::Matrix<double, 9, 1> e;
    e.segment<3>(0) = (ref.delta_R().inverse() * noisy.delta_R()).log();
    e.segment<3>(3) = noisy.delta_v() - ref.delta_v();
    e.segment<3>(6) = noisy.delta_p() - ref.delta_p();
    C += e * e.transpose() / runs;
  }
  const Eigen::Matrix<double, 9, 9> P = ref.covariance().topLeftCorner<9, 9>();
  for (int k = 0; k < 9; ++k) {
    EXPECT_NEAR(C(k, k) / P(k, k), 1.0, 0.25) << "component " << k;
  }
  // Whitened scatter ~ identity: the cross terms are right too.
  const Eigen::LLT<Eigen::Matrix<double, 9, 9>> llt(P);
  const Eigen::Matrix<double, 9, 9> L_inv = llt.matrixL().solve(Eigen::Matrix<double, 9, 9>::Identity());
  const Eigen::Matrix<double, 9, 9> W = L_inv * C * L_inv.transpose();
  EXPECT_LT((W - Eigen::Matrix<double, 9, 9>::Identity()).cwiseAbs().maxCoeff(), 0.3);
  // Bias blocks: the random walk over dt.
  EXPECT_NEAR(ref.covariance()(9, 9), o.gyro_random_walk * o.gyro_random_walk * ref.dt_s(), 1e-15);
}

}  // namespace
}  // namespace slam::vio
