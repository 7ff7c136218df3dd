// The moving-start initialization's pieces (slam/vio/initializer.hpp): the gyro bias from
// synthetic IMU readings and synthetic visual rotations with a known bias, its refusal when the
// data cannot determine it, the relative rotation from synthetic tracks (and its refusal without
// translation parallax), and the velocity / gravity alignment with its encoder-scale check.
#include "initializer.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <random>
#include <vector>

#include "estimator.hpp"
#include "slam/geometry/so3.hpp"

namespace slam::vio::internal {
namespace {

using geometry::SO3;

constexpr double kG = 9.81;
const Eigen::Vector3d kGravity(0.0, 0.0, -kG);

api::Time at(double s) {
  return api::Time::from_ns(static_cast<std::int64_t>(std::llround(s * 1e9)));
}

ImuOptions imu_options() {
  ImuOptions o;
  o.interval_mean_readings = true;
  return o;
}

// A body that turns at w(t) and accelerates at a(t) in the world, integrated at 1 kHz; the IMU
// reads at 200 Hz the interval means plus a bias (and, with a seed, white noise).
struct Motion {
  std::vector<double> t;
  std::vector<SO3> R;
  std::vector<Eigen::Vector3d> v, p;
  std::vector<api::ImuSample> imu;
};

template <typename Rate, typename Accel>
Motion simulate(double T, Rate w_of_t, Accel a_of_t, const Eigen::Vector3d& bg,
                const Eigen::Vector3d& v0, std::mt19937* rng) {
  Motion m;
  const double dt = 0.001;
  SO3 R = SO3::exp(Eigen::Vector3d(0.02, -0.03, 0.4));
  Eigen::Vector3d v = v0, p = Eigen::Vector3d::Zero();
  Eigen::Vector3d angle = Eigen::Vector3d::Zero(), force = Eigen::Vector3d::Zero();
  std::normal_distribution<double> n(0.0, 1.0);
  const auto record = [&](double t) {
    m.t.push_back(t);
    m.R.push_back(R);
    m.v.push_back(v);
    m.p.push_back(p);
  };
  record(0.0);
  api::ImuSample first;
  first.t = at(0.0);
  first.gyro_radps = w_of_t(0.0) + bg;
  first.accel_mps2 = R.inverse() * (a_of_t(0.0) - kGravity);
  m.imu.push_back(first);
  const int steps = static_cast<int>(std::llround(T / dt));
  for (int k = 1; k <= steps; ++k) {
    const double t0 = (k - 1) * dt;
    const Eigen::Vector3d w = w_of_t(t0 + 0.5 * dt), a = a_of_t(t0 + 0.5 * dt);
    const SO3 R_mid = R * SO3::exp(w * 0.5 * dt);
    force += R_mid.inverse() * (a - kGravity) * dt;
    angle += w * dt;
    p += v * dt + 0.5 * a * dt * dt;
    v += a * dt;
    R = R * SO3::exp(w * dt);
    record(k * dt);
    if (k % 5 == 0) {
      api::ImuSample s;
      s.t = at(k * dt);
      s.gyro_radps = angle / 0.005 + bg;
      s.accel_mps2 = force / 0.005;
      if (rng) {
        // Gyro white noise of 1.7e-4 rad/s/sqrt(Hz) at 200 Hz, accel 2e-3 m/s^2/sqrt(Hz).
        s.gyro_radps += 1.7e-4 * std::sqrt(200.0) * Eigen::Vector3d(n(*rng), n(*rng), n(*rng));
        s.accel_mps2 += 2.0e-3 * std::sqrt(200.0) * Eigen::Vector3d(n(*rng), n(*rng), n(*rng));
      }
      m.imu.push_back(s);
      angle.setZero();
      force.setZero();
    }
  }
  return m;
}

std::size_t index_at(const Motion& /*m*/, double t) {
  return static_cast<std::size_t>(std::llround(t / 0.001));
}

// Preintegrations over [t_k, t_k+1] of the motion about the bias `bg_lin`.
std::vector<std::unique_ptr<ImuPreintegration>> preintegrate(const Motion& m,
                                                             const std::vector<double>& stamps,
                                                             const Eigen::Vector3d& bg_lin) {
  std::vector<std::unique_ptr<ImuPreintegration>> out;
  for (std::size_t k = 1; k < stamps.size(); ++k) {
    auto pre = std::make_unique<ImuPreintegration>(at(stamps[k - 1]), bg_lin,
                                                   Eigen::Vector3d::Zero(), imu_options());
    for (const auto& s : m.imu) {
      if (s.t > at(stamps[k - 1]) && s.t <= at(stamps[k])) pre->add(s);
    }
    out.push_back(std::move(pre));
  }
  return out;
}

// Pairs with the true relative rotations, perturbed by `sigma_rad` per axis.
std::vector<RotationPair> pairs_of(const Motion& m, const std::vector<double>& stamps,
                                   const std::vector<std::unique_ptr<ImuPreintegration>>& pres,
                                   double sigma_rad, std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<RotationPair> pairs;
  for (std::size_t k = 1; k < stamps.size(); ++k) {
    SO3 R_rel = m.R[index_at(m, stamps[k - 1])].inverse() * m.R[index_at(m, stamps[k])];
    if (rng && sigma_rad > 0.0)
      R_rel = R_rel * SO3::exp(sigma_rad * Eigen::Vector3d(n(*rng), n(*rng), n(*rng)));
    pairs.push_back({pres[k - 1].get(), R_rel});
  }
  return pairs;
}

std::vector<double> stamps(int pairs, double spacing_s) {
  std::vector<double> s;
  for (int k = 0; k <= pairs; ++k) s.push_back(0.05 + k * spacing_s);
  return s;
}

const Eigen::Vector3d kTrueBias(0.012, -0.008, 0.005);

Eigen::Vector3d turning(double t) {
  return Eigen::Vector3d(0.05 * std::sin(3.0 * t), 0.04 * std::cos(2.0 * t), 0.6);
}
Eigen::Vector3d no_rate(double) { return Eigen::Vector3d::Zero(); }
Eigen::Vector3d no_accel(double) { return Eigen::Vector3d::Zero(); }

// The bias fit over `pairs` pairs `spacing_s` apart of `m`, preintegrated about a zero bias,
// the visual rotations perturbed by `sigma_rad`.
GyroBiasResult fit_bias(const Motion& m, int pairs, double spacing_s, double sigma_rad = 0.0,
                        std::mt19937* rng = nullptr) {
  const auto st = stamps(pairs, spacing_s);
  const auto pres = preintegrate(m, st, Eigen::Vector3d::Zero());
  return solve_gyro_bias(pairs_of(m, st, pres, sigma_rad, rng), Eigen::Vector3d::Zero(), {});
}

TEST(VioInitGyroBias, RecoversTheBiasFromExactVisualRotations) {
  // Noise-free: the residual is only the first-order bias correction's, so the bias comes back
  // to ~1e-6 rad/s (a sign or Jacobian error would leave it at the prior, 0).
  const Motion m = simulate(2.0, turning, no_accel, kTrueBias, Eigen::Vector3d(0.5, 0, 0), nullptr);
  const GyroBiasResult r = fit_bias(m, 6, 0.25);
  ASSERT_TRUE(r.ok) << r.why;
  EXPECT_LT((r.gyro_bias_radps - kTrueBias).norm(), 1e-5) << r.gyro_bias_radps.transpose();
  EXPECT_LT(r.rms_residual_rad, 1e-5);
}

TEST(VioInitGyroBias, RecoversTheBiasFromNoisyRotationsWithinTheirPrecision) {
  // Visual rotations with 3e-4 rad per axis of noise (the KLT tracks agree with the true motion
  // to ~0.06 px, 1e-4 rad at 615 px; the essential matrix spreads it), gyro white noise on. Per
  // pair the bias is seen as e / dt: 3e-4 / 0.25 = 1.2e-3 rad/s, over 6 pairs 4.9e-4 rad/s per
  // axis; the gyro noise adds 1.7e-4 sqrt(0.25) / 0.25 / sqrt(6) = 1.4e-4. The bound, 1.5e-3
  // rad/s on the norm, is ~2.5 sigma of the norm and 10x below the bias itself (0.015 rad/s).
  std::mt19937 rng(7);
  const Motion m = simulate(2.0, turning, no_accel, kTrueBias, Eigen::Vector3d(0.5, 0, 0), &rng);
  const GyroBiasResult r = fit_bias(m, 6, 0.25, 3e-4, &rng);
  ASSERT_TRUE(r.ok) << r.why;
  std::printf("bias error %.2e rad/s, rms %.2e rad, sigma %.2e rad/s\n",
              (r.gyro_bias_radps - kTrueBias).norm(), r.rms_residual_rad, r.sigma_radps);
  EXPECT_LT((r.gyro_bias_radps - kTrueBias).norm(), 1.5e-3);
  EXPECT_LT(r.sigma_radps, 1e-3);
}

TEST(VioInitGyroBias, StraightMotionStillDeterminesTheBias) {
  // Relative rotations measure the bias whether or not the body turns: with no rotation the
  // gyro integrates bg dt against an identity from the camera, and dR/dbg ~ -dt I is full rank.
  // (What straight motion does not give is the encoder scale check, see Alignment below.)
  const Motion m = simulate(2.0, no_rate, no_accel, kTrueBias, Eigen::Vector3d(0.5, 0, 0), nullptr);
  const GyroBiasResult r = fit_bias(m, 6, 0.25);
  ASSERT_TRUE(r.ok) << r.why;
  EXPECT_LT((r.gyro_bias_radps - kTrueBias).norm(), 1e-5);
}

TEST(VioInitGyroBias, RefusesWhatCannotDetermineIt) {
  const Motion m = simulate(2.0, turning, no_accel, kTrueBias, Eigen::Vector3d(0.5, 0, 0), nullptr);
  // No pairs at all.
  EXPECT_FALSE(solve_gyro_bias({}, Eigen::Vector3d::Zero(), {}).ok);
  // Two pairs 10 ms long: the information (sum dt^2 = 2e-4 s^2) leaves the bias at 3e-4 /
  // sqrt(2e-4) = 0.02 rad/s, beyond the 2e-3 accepted.
  {
    const GyroBiasResult r = fit_bias(m, 2, 0.01);
    EXPECT_FALSE(r.ok);
    EXPECT_STREQ(r.why, "bias not determined");
    EXPECT_GT(r.sigma_radps, 2e-3);
  }
  // A pair whose visual rotation is off by 0.02 rad (a bad essential matrix): inconsistent.
  {
    const auto st = stamps(6, 0.25);
    const auto pres = preintegrate(m, st, Eigen::Vector3d::Zero());
    auto pairs = pairs_of(m, st, pres, 0.0, nullptr);
    pairs[3].R_imui_imuj_visual =
        pairs[3].R_imui_imuj_visual * SO3::exp(Eigen::Vector3d(0.0, 0.02, 0.0));
    const GyroBiasResult r = solve_gyro_bias(pairs, Eigen::Vector3d::Zero(), {});
    EXPECT_FALSE(r.ok);
    EXPECT_STREQ(r.why, "rotations inconsistent");
  }
}

// Tracks of random points 2-6 m in front of camera a, seen from camera b at (R_ca_cb, C_b).
// With `noise_px`, Gaussian pixel noise at 615 px focal on camera b's observations.
void make_tracks(const SO3& R_ca_cb, const Eigen::Vector3d& C_b, std::vector<FeatureObservation>* a,
                 std::vector<FeatureObservation>* b, double noise_px = 0.0) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0), d(2.0, 6.0);
  std::normal_distribution<double> n(0.0, noise_px / 615.0 + 1e-300);
  for (std::uint64_t id = 1; id <= 120; ++id) {
    const double z = d(rng);
    const Eigen::Vector3d P_a(0.5 * u(rng) * z, 0.4 * u(rng) * z, z);
    const Eigen::Vector3d P_b = R_ca_cb.inverse() * (P_a - C_b);
    if (P_b.z() < 0.5) continue;
    FeatureObservation fa, fb;
    fa.id = fb.id = id;
    fa.xy = P_a.head<2>() / P_a.z();
    fb.xy = P_b.head<2>() / P_b.z();
    if (noise_px > 0.0) fb.xy += Eigen::Vector2d(n(rng), n(rng));
    a->push_back(fa);
    b->push_back(fb);
  }
}

TEST(VioInitRelativeRotation, RecoversTheRotationWithTranslation) {
  // Mostly forward, as a robot drives: 0.3 m at 2-6 m depth (~30 px of parallax).
  const SO3 R = SO3::exp(Eigen::Vector3d(0.01, 0.08, -0.02));
  const Eigen::Vector3d C(0.05, 0.0, 0.3);
  std::vector<FeatureObservation> a, b;
  make_tracks(R, C, &a, &b);
  // The gyro's rotation, off by 0.01 rad (a bias of 0.05 rad/s over 0.2 s): the start only.
  const SO3 prior = R * SO3::exp(Eigen::Vector3d(0.006, -0.008, 0.0));
  const VisualRotation vr = relative_rotation(a, b, prior, {});
  ASSERT_TRUE(vr.ok) << vr.why;
  EXPECT_LT((R.inverse() * vr.R_ca_cb).log().norm(), 1e-7);
  EXPECT_LT((vr.t_dir_ca - C.normalized()).norm(), 1e-6);
  EXPECT_GT(vr.inliers, 100);
}

TEST(VioInitRelativeRotation, IsPreciseWithTrackNoise) {
  // 0.1 px of noise (the KLT tracks agree with the true motion to 0.06 px median, 0.3 px p99):
  // the rotation to 3e-4 rad, ~40x below the 0.01 rad the prior was off, and the 3e-4 assumed per
  // pair by the bias fit.
  const SO3 R = SO3::exp(Eigen::Vector3d(0.01, 0.08, -0.02));
  const Eigen::Vector3d C(0.05, 0.0, 0.3);
  std::vector<FeatureObservation> a, b;
  make_tracks(R, C, &a, &b, 0.1);
  const SO3 prior = R * SO3::exp(Eigen::Vector3d(0.006, -0.008, 0.0));
  const VisualRotation vr = relative_rotation(a, b, prior, {});
  ASSERT_TRUE(vr.ok) << vr.why;
  std::printf("rotation error %.2e rad, %d inliers, parallax %.1f px\n",
              (R.inverse() * vr.R_ca_cb).log().norm(), vr.inliers, vr.parallax_px);
  EXPECT_LT((R.inverse() * vr.R_ca_cb).log().norm(), 3e-4);
}

TEST(VioInitRelativeRotation, RefusesPureRotationAndStandingStill) {
  // No translation: the essential matrix is undefined (and its rotation unreliable).
  const SO3 R = SO3::exp(Eigen::Vector3d(0.0, 0.1, 0.0));
  std::vector<FeatureObservation> a, b;
  make_tracks(R, Eigen::Vector3d::Zero(), &a, &b);
  const VisualRotation vr = relative_rotation(a, b, R, {});
  EXPECT_FALSE(vr.ok);
  EXPECT_STREQ(vr.why, "little parallax");
  EXPECT_LT(vr.parallax_px, 1e-6);
  // Too few common tracks.
  a.resize(10);
  b.resize(10);
  EXPECT_STREQ(relative_rotation(a, b, R, {}).why, "few common tracks");
}

std::vector<AlignmentFrame> alignment_frames(
    const Motion& m, const std::vector<double>& st,
    const std::vector<std::unique_ptr<ImuPreintegration>>& pres, double encoder_scale) {
  std::vector<AlignmentFrame> frames;
  for (std::size_t k = 0; k < st.size(); ++k) {
    const std::size_t i = index_at(m, st[k]);
    AlignmentFrame f;
    f.pre = k == 0 ? nullptr : pres[k - 1].get();
    f.v_encoder_imu_mps = encoder_scale * (m.R[i].inverse() * m.v[i]);
    frames.push_back(f);
  }
  return frames;
}

// Speeding up and slowing down (+-1 m/s^2 at 0.8 Hz) while weaving: the change of acceleration
// is what makes the encoder scale observable (sigma ~0.04 here; ~0.08 at +-0.6 m/s^2, 0.3 Hz).
Eigen::Vector3d accelerating(double t) {
  return Eigen::Vector3d(1.0 * std::cos(5.0 * t), 0.8 * std::sin(4.0 * t), 0.0);
}

// 2 s of `motion`, 6 pairs 0.25 s apart, preintegrated at the true bias; the encoders read
// `encoder_scale` times the true velocity.
struct AlignmentCase {
  Motion m;
  std::vector<double> st = stamps(6, 0.25);
  AlignmentResult r;
};
template <typename Rate, typename Accel>
AlignmentCase align_case(Rate w_of_t, Accel a_of_t, const Eigen::Vector3d& v0,
                         double encoder_scale) {
  AlignmentCase c;
  c.m = simulate(2.0, w_of_t, a_of_t, kTrueBias, v0, nullptr);
  const auto pres = preintegrate(c.m, c.st, kTrueBias);
  c.r = align_velocity_gravity(alignment_frames(c.m, c.st, pres, encoder_scale), kTrueBias, {});
  return c;
}

TEST(VioInitAlignment, RecoversGravityAndVelocity) {
  const AlignmentCase c = align_case(turning, accelerating, Eigen::Vector3d(0.5, 0.1, 0), 1.0);
  const Motion& m = c.m;
  const auto& st = c.st;
  const AlignmentResult& r = c.r;
  ASSERT_TRUE(r.ok) << r.why;
  std::printf("|g| %.4f, encoder scale %.4f +- %.4f\n", r.gravity_norm_mps2, r.encoder_scale,
              r.encoder_scale_sigma);
  const std::size_t i0 = index_at(m, st.front()), in = index_at(m, st.back());
  const Eigen::Vector3d g_true = m.R[i0].inverse() * kGravity;
  // The gravity direction to 1 mrad (the accel bias is zero here; a real 0.03 m/s^2 tilts it by 3).
  EXPECT_LT(std::acos(std::clamp(r.g_imu0.normalized().dot(g_true.normalized()), -1.0, 1.0)), 1e-3);
  EXPECT_NEAR(r.gravity_norm_mps2, kG, 0.05);
  EXPECT_LT((r.v_imu_mps.back() - m.R[in].inverse() * m.v[in]).norm(), 0.01);
  EXPECT_TRUE(r.scale_checked);
  EXPECT_NEAR(r.encoder_scale, 1.0, 0.02);
}

TEST(VioInitAlignment, RefusesAnEncoderScaleTheImuContradicts) {
  // Both wheels over-reading by 40% (equal slip, which Eq. 9 cannot see) while accelerating.
  const AlignmentResult r = align_case(turning, accelerating, Eigen::Vector3d(0.5, 0.1, 0), 1.4).r;
  std::printf("encoder scale %.4f +- %.4f: %s\n", r.encoder_scale, r.encoder_scale_sigma, r.why);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(r.scale_checked);
  EXPECT_NEAR(r.encoder_scale, 1.4, 0.1);
}

TEST(VioInitAlignment, ConstantVelocityLeavesTheScaleUnchecked) {
  // Straight at constant speed the IMU sees no change of velocity: the encoder scale is not
  // observable and is taken as is (the encoder is the anchor), reported unchecked.
  const AlignmentResult r = align_case(no_rate, no_accel, Eigen::Vector3d(0.5, 0.0, 0), 1.3).r;
  ASSERT_TRUE(r.ok) << r.why;
  EXPECT_FALSE(r.scale_checked);
}

}  // namespace
}  // namespace slam::vio::internal

namespace slam::vio::internal {
namespace {

// The Estimator driven with packets of a robot driving straight at 0.4 m/s on a level floor,
// 30 Hz frames without tracks (a bare floor), the IMU at 200 Hz with a gyro bias.
struct Drive {
  EstimatorOptions options;
  Eigen::Vector3d bias = Eigen::Vector3d(0.004, -0.003, 0.002);
  std::vector<WindowState> states;

  void run(double T, const std::function<double(double)>& phi_of_t) {
    Estimator est(options);
    double t_prev = 0.0;
    for (int k = 0; k * (1.0 / 30.0) <= T; ++k) {
      const double t = k / 30.0;
      FramePacket p;
      p.t = at(t);
      if (k > 0) {
        for (double s = t_prev; s < t + 1e-9; s += 0.005) {
          api::ImuSample r;
          r.t = at(std::min(s, t));
          r.gyro_radps = bias;
          r.accel_mps2 = Eigen::Vector3d(0.0, 0.0, kG);
          p.imu.push_back(r);
        }
        if (p.imu.back().t != at(t)) {
          api::ImuSample r = p.imu.back();
          r.t = at(t);
          p.imu.push_back(r);
        }
        p.encoder.valid = true;
        p.encoder.v_imu_mps = Eigen::Vector3d(0.4, 0.0, 0.0);
        p.encoder.phi = phi_of_t(t);
      }
      states.push_back(est.process(p));
      t_prev = t;
    }
  }
};

TEST(VioInitEstimator, WithoutTracksFallsBackToThePriorBiasFlagged) {
  Drive d;
  d.run(4.0, [](double) { return 1.0; });
  int first = -1;
  for (std::size_t i = 0; i < d.states.size(); ++i) {
    if (d.states[i].state == TrackingState::kTracking ||
        d.states[i].state == TrackingState::kLost) {
      first = static_cast<int>(i);
      break;
    }
  }
  ASSERT_GE(first, 0) << "never initialized";
  const WindowState& s = d.states[static_cast<std::size_t>(first)];
  // Moving since the second frame (1/30 s), no tracks: the fallback after
  // init_max_wait_untracked_s (0.25 s), at the next frame.
  EXPECT_NEAR(s.t.seconds(), 1.0 / 30.0 + d.options.init_max_wait_untracked_s, 1.0 / 30.0);
  EXPECT_TRUE(s.issues & kIssueInitBiasPrior);
  for (int i = 0; i < first; ++i)
    EXPECT_EQ(d.states[static_cast<std::size_t>(i)].issues & kIssueInitBiasPrior, 0u);
}

TEST(VioInitEstimator, IsRefusedWhileTheWheelsSlipAndRetried) {
  Drive d;
  d.run(4.0, [](double t) { return t < 1.5 ? 0.3 : 1.0; });
  int first = -1;
  for (std::size_t i = 0; i < d.states.size(); ++i) {
    const WindowState& s = d.states[i];
    if (s.state == TrackingState::kTracking || s.state == TrackingState::kLost) {
      first = static_cast<int>(i);
      break;
    }
    if (i > 0 && s.t.seconds() < 1.5) {
      EXPECT_TRUE(s.issues & kIssueInitFailed) << s.t.seconds();
    }
  }
  ASSERT_GE(first, 0) << "never initialized after the slip";
  // The wait (here the one without tracks) starts again when phi_k recovers.
  EXPECT_GE(d.states[static_cast<std::size_t>(first)].t.seconds(),
            1.5 + d.options.init_max_wait_untracked_s - 0.01);
}

}  // namespace
}  // namespace slam::vio::internal
