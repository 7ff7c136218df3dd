#include "slam/odometry/slip_detector.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <variant>
#include <vector>

#include "sim/world.hpp"

namespace slam::odometry {
namespace {

constexpr double kR = 0.0825;
constexpr double kB = 0.40;

api::Time at(double t_s) {
  return api::Time::from_ns(static_cast<std::int64_t>(std::llround(t_s * 1e9)));
}
double sec(api::Time t) { return static_cast<double>(t.ns()) * 1e-9; }

// What the robot does at time t: forward speed, yaw rate, slip ratio per wheel (contact speed =
// (1 - s) * rim speed, as the simulator defines it).
struct Motion {
  double v_mps = 0.0;
  double omega_radps = 0.0;
  double slip_left = 0.0;
  double slip_right = 0.0;
};
using Profile = std::function<Motion(double t_s)>;

// Noise at the level of the simulator's calibration: 4096-count encoders at 100 Hz, a BMI055
// gyro (2.4e-4 rad/s/sqrt(Hz)) at 200 Hz with a constant bias, plus white wheel-rate noise.
struct SensorModel {
  double counts_per_rev = 4096.0;  // 0: no quantization
  double wheel_rate_noise_radps = 0.0;
  double gyro_noise_density = 2.4e-4;
  double gyro_bias_z_radps = 0.004;
  unsigned seed = 7;
};

using Sample = std::variant<api::ImuSample, api::WheelSample>;

// Time-ordered IMU (200 Hz) and wheel (100 Hz) samples of `profile` from t = 1 s for `seconds`,
// integrated at 1 kHz.
std::vector<Sample> generate(const Profile& profile, double seconds, const SensorModel& m = {}) {
  std::mt19937 rng(m.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<Sample> out;
  double left = 0.0, right = 0.0, yaw_sum = 0.0;
  const double dt = 1e-3;
  const int steps = static_cast<int>(std::lround(seconds / dt));
  auto quantize = [&](double a) {
    if (m.counts_per_rev <= 0.0) return a;
    const double tick = 2 * M_PI / m.counts_per_rev;
    return std::floor(a / tick) * tick;
  };
  for (int k = 0; k <= steps; ++k) {
    const double t = 1.0 + k * dt;
    if (k > 0) {
      const Motion mo = profile(t - 0.5 * dt);
      const double contact_l = mo.v_mps - 0.5 * kB * mo.omega_radps;
      const double contact_r = mo.v_mps + 0.5 * kB * mo.omega_radps;
      left += contact_l / (1.0 - mo.slip_left) / kR * dt;
      right += contact_r / (1.0 - mo.slip_right) / kR * dt;
      yaw_sum += mo.omega_radps * dt;
    }
    if (k % 5 == 0) {  // 200 Hz gyro: mean rate over its interval
      api::ImuSample imu;
      imu.t = at(t);
      const double mean = k == 0 ? 0.0 : yaw_sum / 5e-3;
      imu.gyro_radps = Eigen::Vector3d(0.0, 0.0,
                                       mean + m.gyro_bias_z_radps +
                                           m.gyro_noise_density * std::sqrt(200.0) * normal(rng));
      imu.accel_mps2 = Eigen::Vector3d(0, 0, 9.81);
      out.emplace_back(imu);
      yaw_sum = 0.0;
    }
    if (k % 10 == 0) {  // 100 Hz encoders
      if (m.wheel_rate_noise_radps > 0.0 && k > 0) {
        left += m.wheel_rate_noise_radps * 0.01 * normal(rng);
        right += m.wheel_rate_noise_radps * 0.01 * normal(rng);
      }
      out.emplace_back(api::WheelSample{at(t), quantize(left), quantize(right)});
    }
  }
  return out;
}

SlipDetectorOptions test_options() {
  SlipDetectorOptions o;
  o.encoder.wheel_radius_m = kR;
  o.encoder.track_width_m = kB;
  return o;
}

struct Outcome {
  std::vector<SlipUpdate> updates;
  std::vector<SlipEvent> events;
  double bias_z = 0.0;
};

Outcome run(const std::vector<Sample>& samples, const SlipDetectorOptions& o = test_options(),
        std::function<void(SlipDetector&)> setup = {}) {
  Outcome r;
  SlipDetector d(o, [&](const SlipUpdate& u) { r.updates.push_back(u); });
  if (setup) setup(d);
  for (const Sample& s : samples) std::visit([&](const auto& x) { d.push(x); }, s);
  d.finish();
  r.events = d.events();
  r.bias_z = d.gyro_bias_z_radps();
  return r;
}

// 2 s at rest (the bias is learned), then 0.5 m/s straight ahead (speed reached over 0.5 s).
Motion cruise(double t) {
  Motion m;
  if (t > 3.0) m.v_mps = 0.5 * std::min(1.0, (t - 3.0) / 0.5);
  return m;
}

Profile with_slip(Profile base, double t0, double t1, double s_left, double s_right) {
  return [=](double t) {
    Motion m = base(t);
    if (t >= t0 && t < t1) {
      m.slip_left = s_left;
      m.slip_right = s_right;
    }
    return m;
  };
}

double first_time(const Outcome& r, const std::function<bool(const SlipUpdate&)>& pred) {
  for (const SlipUpdate& u : r.updates) {
    if (pred(u)) return sec(u.t);
  }
  return NAN;
}

TEST(SlipDetector, LeftWheelSpinIsDetectedWithinLatencyAndLabelledLeft) {
  const Outcome r = run(generate(with_slip(cruise, 6.0, 7.0, 0.5, 0.0), 10.0));
  ASSERT_EQ(r.events.size(), 1u);
  const SlipEvent& e = r.events[0];
  EXPECT_GE(sec(e.t_start), 6.0);
  EXPECT_LE(sec(e.t_start) - 6.0, 0.1);  // well inside the 0.3 s requirement
  EXPECT_EQ(e.wheel, api::SlipInterval::Wheel::kLeft);
  EXPECT_GE(sec(e.t_end), 7.0);
  EXPECT_LE(sec(e.t_end), 7.1);
  // The left rim over-reads by 0.5 m/s: the encoder yaw rate is 1.25 rad/s below the gyro's.
  EXPECT_NEAR(e.peak_yaw_rate_diff_radps, -0.5 / kB, 0.05);
  const double detected = first_time(r, [](const SlipUpdate& u) { return u.slip_started; });
  EXPECT_NEAR(detected, sec(e.t_start), 1e-9);
}

TEST(SlipDetector, RightWheelSpinIsLabelledRight) {
  const Outcome r = run(generate(with_slip(cruise, 6.0, 6.8, 0.0, 0.4), 9.0));
  ASSERT_EQ(r.events.size(), 1u);
  EXPECT_EQ(r.events[0].wheel, api::SlipInterval::Wheel::kRight);
  EXPECT_GT(r.events[0].peak_yaw_rate_diff_radps, 0.0);
}

TEST(SlipDetector, DrivingBackwardFlipsTheWheelAttribution) {
  const Profile reverse = [](double t) {
    Motion m = cruise(t);
    m.v_mps = -m.v_mps;
    return m;
  };
  const Outcome r = run(generate(with_slip(reverse, 6.0, 7.0, 0.5, 0.0), 9.0));
  ASSERT_EQ(r.events.size(), 1u);
  EXPECT_EQ(r.events[0].wheel, api::SlipInterval::Wheel::kLeft);
  EXPECT_GT(r.events[0].peak_yaw_rate_diff_radps, 0.0);  // the sign flipped, the wheel did not
}

TEST(SlipDetector, WheelSlipDuringATurnInPlaceIsDetected) {
  const Profile turn = [](double t) {
    Motion m;
    if (t > 3.0) m.omega_radps = 1.5 * std::min(1.0, (t - 3.0) / 0.3);
    if (t >= 5.0 && t < 6.0) m.slip_left = 0.4;
    return m;
  };
  const Outcome r = run(generate(turn, 8.0));
  ASSERT_EQ(r.events.size(), 1u);
  EXPECT_GE(sec(r.events[0].t_start), 5.0);
  EXPECT_LE(sec(r.events[0].t_start) - 5.0, 0.1);
}

TEST(SlipDetector, BothWheelsSpinningEquallyIsInvisibleToTheYawRateTest) {
  // Equal slip ratios keep the encoder yaw rate equal to the gyro's: Eq. 9 cannot see it.
  const Outcome r = run(generate(with_slip(cruise, 6.0, 7.0, 0.3, 0.3), 9.0));
  EXPECT_TRUE(r.events.empty());
}

TEST(SlipDetector, UnequalSlipOfBothWheelsIsDetected) {
  const Outcome r = run(generate(with_slip(cruise, 6.0, 7.2, 0.4, 0.25), 9.0));
  ASSERT_EQ(r.events.size(), 1u);
  EXPECT_LE(sec(r.events[0].t_start) - 6.0, 0.3);
}

TEST(SlipDetector, PhiFallsAtChiDuringSlipAndRecoversAfter) {
  SlipDetectorOptions o = test_options();
  o.chi_per_s = 5.0;       // 0.2 s from 1 to 0
  o.recovery_per_s = 2.0;  // 0.5 s from 0 to 1
  const Outcome r = run(generate(with_slip(cruise, 6.0, 7.0, 0.5, 0.0), 9.0), o);
  const double t_drop = first_time(r, [](const SlipUpdate& u) { return u.phi < 1.0; });
  const double t_zero = first_time(r, [](const SlipUpdate& u) { return u.phi == 0.0; });
  EXPECT_GE(t_drop, 6.0);
  EXPECT_LE(t_drop, 6.05);
  EXPECT_NEAR(t_zero - t_drop, 1.0 / o.chi_per_s, 0.02);
  // Falls monotonically and stays at 0 until the slip ends.
  double previous = 1.0;
  for (const SlipUpdate& u : r.updates) {
    const double t = sec(u.t);
    if (t >= t_drop && t <= t_zero) {
      EXPECT_LE(u.phi, previous + 1e-12) << t;
      previous = u.phi;
    }
    if (t > t_zero && t < 6.99) {
      EXPECT_EQ(u.phi, 0.0) << t;
    }
    if (t < 6.0) {
      EXPECT_EQ(u.phi, 1.0) << t;
    }
  }
  // Recovery: starts once the rates agree (after the slip and the window), full after 1 / rate.
  const double t_up = first_time(r, [](const SlipUpdate& u) { return sec(u.t) > 7.0 && u.phi > 0.0; });
  const double t_one =
      first_time(r, [](const SlipUpdate& u) { return sec(u.t) > 7.0 && u.phi == 1.0; });
  EXPECT_GE(t_up, 7.0);
  EXPECT_LE(t_up, 7.1);
  EXPECT_NEAR(t_one - t_up, 1.0 / o.recovery_per_s, 0.02);
  EXPECT_EQ(r.updates.back().phi, 1.0);
}

TEST(SlipDetector, PhiHoldsInTheHysteresisBand) {
  // A large slip, then a mild one whose difference lies between agree_ratio * beta and beta:
  // phi neither falls further nor recovers, and the event stays open until the rates agree.
  SlipDetectorOptions o = test_options();
  o.beta_radps = 0.12;
  o.agree_ratio = 0.5;  // agreement below 0.06 rad/s
  // Mild: left over-reads by 0.5 * 0.5/(1-s) - 0.5... choose s so that the diff is ~0.09 rad/s:
  // rim - contact = contact * s / (1 - s) = 0.036 m/s -> diff 0.09 rad/s.
  const double s_mild = 0.036 / (0.5 + 0.036);
  const Profile p = [=](double t) {
    Motion m = cruise(t);
    if (t >= 6.0 && t < 6.5) m.slip_left = 0.5;
    if (t >= 6.5 && t < 7.5) m.slip_left = s_mild;
    return m;
  };
  const Outcome r = run(generate(p, 9.0), o);
  double phi_at_band_start = NAN;
  for (const SlipUpdate& u : r.updates) {
    const double t = sec(u.t);
    if (t > 6.6 && t < 7.45) {
      EXPECT_GT(std::abs(u.yaw_rate_diff_radps), 0.06) << t;
      EXPECT_LT(std::abs(u.yaw_rate_diff_radps), 0.12) << t;
      if (std::isnan(phi_at_band_start)) phi_at_band_start = u.phi;
      EXPECT_EQ(u.phi, phi_at_band_start) << t;
      EXPECT_TRUE(u.slipping) << t;
    }
  }
  ASSERT_EQ(r.events.size(), 1u);
  EXPECT_NEAR(sec(r.events[0].t_end), 7.5, 0.1);
}

TEST(SlipDetector, NoFalseAlarmUnderCalibrationNoiseWhileDrivingAndTurning) {
  // 60 s of accelerating, cruising at up to 1.2 m/s, arcs, braking and turns in place, with
  // encoder quantization, wheel-rate noise at the calibration's level and a biased noisy gyro.
  const Profile p = [](double t) {
    Motion m;
    if (t < 3.0) return m;
    const double phase = std::fmod(t - 3.0, 12.0);
    if (phase < 4.0) {
      m.v_mps = 1.2 * std::sin(M_PI * phase / 8.0);
    } else if (phase < 8.0) {
      m.v_mps = 0.6;
      m.omega_radps = 0.8 * std::sin(M_PI * (phase - 4.0) / 4.0);
    } else {
      m.omega_radps = (phase < 10.0 ? 1.5 : -1.5) * std::sin(M_PI * std::fmod(phase - 8.0, 2.0) / 2.0);
    }
    return m;
  };
  for (unsigned seed : {1u, 2u, 3u}) {
    SensorModel noise;
    noise.wheel_rate_noise_radps = 0.0626;  // the simulator's calibration figure
    noise.seed = seed;
    const Outcome r = run(generate(p, 60.0, noise));
    EXPECT_TRUE(r.events.empty()) << "seed " << seed << ": " << r.events.size() << " events, first at "
                                  << (r.events.empty() ? 0.0 : sec(r.events[0].t_start));
    double min_phi = 1.0, max_diff = 0.0;
    for (const SlipUpdate& u : r.updates) {
      min_phi = std::min(min_phi, u.phi);
      max_diff = std::max(max_diff, std::abs(u.yaw_rate_diff_radps));
    }
    EXPECT_EQ(min_phi, 1.0) << "seed " << seed;
    EXPECT_LT(max_diff, 0.5 * test_options().beta_radps) << "seed " << seed;
  }
}

TEST(SlipDetector, TurnInPlaceWithoutSlipIsNotASlip) {
  const Profile p = [](double t) {
    Motion m;
    if (t > 3.0) m.omega_radps = 2.0 * std::min(1.0, (t - 3.0) / 0.3);
    return m;
  };
  const Outcome r = run(generate(p, 10.0));
  EXPECT_TRUE(r.events.empty());
  for (const SlipUpdate& u : r.updates) EXPECT_EQ(u.phi, 1.0);
  // ... and the encoder yaw rate is indeed 2 rad/s there: the test is not vacuous.
  EXPECT_NEAR(r.updates.back().encoder_yaw_rate_radps, 2.0, 0.02);
}

TEST(SlipDetector, GyroBiasIsLearnedAtRest) {
  SensorModel m;
  m.gyro_bias_z_radps = 0.2;  // far above beta: without the bias every straight would slip
  const Outcome r = run(generate(cruise, 8.0, m));
  EXPECT_NEAR(r.bias_z, 0.2, 0.002);
  EXPECT_TRUE(r.events.empty());
}

TEST(SlipDetector, GivenGyroBiasIsUsed) {
  // Moving from the first sample: no rest to learn the bias from.
  const Profile moving = [](double) { return Motion{0.5, 0.0, 0.0, 0.0}; };
  SensorModel m;
  m.gyro_bias_z_radps = 0.2;
  const std::vector<Sample> samples = generate(moving, 5.0, m);
  EXPECT_FALSE(run(samples).events.empty());  // unknown bias: a false slip, the test can fail
  const Outcome r = run(samples, test_options(),
                    [](SlipDetector& d) { d.set_gyro_bias(Eigen::Vector3d(0, 0, 0.2)); });
  EXPECT_TRUE(r.events.empty());
  EXPECT_NEAR(r.bias_z, 0.2, 1e-12);
}

TEST(SlipDetector, GyroBiasInTheImuFrameIsRotatedToTheBody) {
  // IMU mounted upside down (180 deg about x): its z axis is the body's -z.
  SlipDetectorOptions o = test_options();
  o.encoder.T_body_imu.linear() =
      Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  SlipDetector d(o);
  d.set_gyro_bias(Eigen::Vector3d(0, 0, 0.1));
  EXPECT_NEAR(d.gyro_bias_z_radps(), -0.1, 1e-12);
}

TEST(SlipDetector, EncoderJumpIsReportedAndNotASlip) {
  std::vector<Sample> samples = generate(cruise, 8.0);
  // A glitch: one wheel sample at 6 s reads 40 rad too much on the left.
  for (Sample& s : samples) {
    if (auto* w = std::get_if<api::WheelSample>(&s); w && w->t == at(6.0)) w->left_rad += 40.0;
  }
  const Outcome r = run(samples);
  EXPECT_TRUE(r.events.empty());
  int jumps = 0;
  for (const SlipUpdate& u : r.updates) {
    if (u.twist.status == EncoderStatus::kJump) {
      ++jumps;
      EXPECT_FALSE(u.gyro_available);
      EXPECT_EQ(u.yaw_rate_diff_radps, 0.0);
    }
    EXPECT_EQ(u.phi, 1.0);
  }
  EXPECT_EQ(jumps, 2);  // into the glitch and back out of it
}

TEST(SlipDetector, LateGyroGivesTheSameResultAsInOrderSamples) {
  const std::vector<Sample> samples = generate(with_slip(cruise, 6.0, 7.0, 0.5, 0.0), 9.0);
  // Deliver each IMU sample 80 ms late (after the wheel samples of that time).
  std::vector<std::pair<double, Sample>> delayed;
  for (const Sample& s : samples) {
    const double t = std::visit([](const auto& x) { return sec(x.t); }, s);
    delayed.emplace_back(std::holds_alternative<api::ImuSample>(s) ? t + 0.08 : t, s);
  }
  std::stable_sort(delayed.begin(), delayed.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Sample> reordered;
  for (auto& [t, s] : delayed) reordered.push_back(s);
  const Outcome a = run(samples), b = run(reordered);
  ASSERT_EQ(a.updates.size(), b.updates.size());
  for (std::size_t i = 0; i < a.updates.size(); ++i) {
    EXPECT_EQ(a.updates[i].t, b.updates[i].t);
    EXPECT_EQ(a.updates[i].gyro_available, b.updates[i].gyro_available) << i;
    EXPECT_DOUBLE_EQ(a.updates[i].phi, b.updates[i].phi) << i;
  }
  ASSERT_EQ(a.events.size(), 1u);
  ASSERT_EQ(b.events.size(), 1u);
  EXPECT_EQ(a.events[0].t_start, b.events[0].t_start);
}

TEST(SlipDetector, WithoutGyroPhiIsHeldAndNothingIsDetected) {
  std::vector<Sample> wheels_only;
  for (const Sample& s : generate(with_slip(cruise, 6.0, 7.0, 0.5, 0.0), 9.0)) {
    if (std::holds_alternative<api::WheelSample>(s)) wheels_only.push_back(s);
  }
  const Outcome r = run(wheels_only);
  EXPECT_TRUE(r.events.empty());
  ASSERT_FALSE(r.updates.empty());
  for (const SlipUpdate& u : r.updates) {
    EXPECT_FALSE(u.gyro_available);
    EXPECT_EQ(u.phi, 1.0);
  }
}

TEST(SlipDetector, OpenEventIsVisibleAndClosedByFinish) {
  SlipDetector d(test_options());
  for (const Sample& s : generate(with_slip(cruise, 6.0, 20.0, 0.5, 0.0), 7.0)) {
    std::visit([&](const auto& x) { d.push(x); }, s);
  }
  ASSERT_TRUE(d.open_event().has_value());
  EXPECT_TRUE(d.state().slipping);
  EXPECT_TRUE(d.events().empty());
  d.finish();
  EXPECT_FALSE(d.open_event().has_value());
  ASSERT_EQ(d.events().size(), 1u);
  EXPECT_NEAR(sec(d.events()[0].t_end), 8.0, 1e-6);
}

TEST(SlipDetector, BadOptionsThrow) {
  SlipDetectorOptions o = test_options();
  o.beta_radps = 0.0;
  EXPECT_THROW(SlipDetector{o}, std::invalid_argument);
  o = test_options();
  o.agree_ratio = 1.5;
  EXPECT_THROW(SlipDetector{o}, std::invalid_argument);
  o = test_options();
  o.encoder.track_width_m = -1.0;
  EXPECT_THROW(SlipDetector{o}, std::invalid_argument);
}

}  // namespace
}  // namespace slam::odometry

// The simulator's robot, IMU and encoder models (physics at 1 kHz, traction, bias walk, count
// quantization): driving with two forced slips and a turn in place.
namespace slam::odometry {
namespace {

struct SimRun {
  std::vector<SlipEvent> events;
  std::vector<api::SlipInterval> truth;
};

SimRun drive(const std::vector<sim::SlipEvent>& slips) {
  sim::WorldOptions wo;
  wo.slip_events = slips;
  wo.seed = 3;
  sim::World world(wo, 0.0, 0.0, 0.0);
  const api::Calibration cal = world.calibration(api::CameraIntrinsics{});
  SlipDetector detector(SlipDetectorOptions::from_calibration(cal));
  sim::WorldCallbacks cb;
  cb.on_imu = [&](const api::ImuSample& s) { detector.push(s); };
  cb.on_wheels = [&](const api::WheelSample& s) { detector.push(s); };
  world.set_callbacks(cb);
  // Rest 1.5 s, straight at 0.6 m/s, turn in place at 1.2 rad/s, straight again.
  world.set_controller([&](double t, const sim::BodyState&) -> Eigen::Vector2d {
    if (t < 1.5) return Eigen::Vector2d::Zero();
    if (t < 6.0) return world.robot().wheel_rates_for(0.6, 0.0);
    if (t < 8.0) return world.robot().wheel_rates_for(0.0, 1.2);
    return world.robot().wheel_rates_for(0.6, 0.0);
  });
  world.advance_to(11.0);
  detector.finish();
  return {detector.events(), world.slip_intervals()};
}

TEST(SlipDetectorOnSimulator, ForcedSlipsAreDetectedAndNothingElse) {
  // Sim time 3-4 s: left wheel spins (s = 0.5); 9-9.6 s: right wheel skids (s = -0.3).
  const SimRun r = drive({{3.0, 4.0, {0.5, 0.0}}, {9.0, 9.6, {0.0, -0.3}}});
  ASSERT_EQ(r.truth.size(), 2u);
  ASSERT_EQ(r.events.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const double latency = api::seconds_between(r.events[i].t_start, r.truth[i].t_start);
    EXPECT_GE(latency, 0.0) << i;
    EXPECT_LE(latency, 0.3) << i;
    EXPECT_GE(api::seconds_between(r.events[i].t_end, r.truth[i].t_end), -0.1) << i;
    EXPECT_LE(api::seconds_between(r.events[i].t_end, r.truth[i].t_end), 0.3) << i;
  }
  EXPECT_EQ(r.events[0].wheel, api::SlipInterval::Wheel::kLeft);
  // A skidding right wheel under-reads, which the sign rule cannot tell from a spinning left one.
  EXPECT_EQ(r.events[1].wheel, api::SlipInterval::Wheel::kLeft);
}

TEST(SlipDetectorOnSimulator, DrivingAndTurningInPlaceWithoutSlipIsQuiet) {
  const SimRun r = drive({});
  EXPECT_TRUE(r.truth.empty());
  EXPECT_TRUE(r.events.empty());
}

}  // namespace
}  // namespace slam::odometry
