// The "ims" pipeline end to end: a still IMU stream gives no motion (and no initialization), a
// short simulated sequence recorded here with the sim library is tracked within an ATE bound,
// and bad input (IMU gaps and out-of-order samples, encoder jumps, textureless frames) is
// reported per frame without NaN poses.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <random>
#include <variant>

#include "sim/recorder.hpp"
#include "sim/scenario.hpp"
#include "slam/eval/ate.hpp"
#include "slam/geometry/stamped_pose.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/trajectory.hpp"
#include "slam/vio/ims_system.hpp"

#include "../covered_lens.hpp"

namespace slam {
namespace {

namespace fs = std::filesystem;

api::Time at(double s) { return api::Time::from_ns(static_cast<std::int64_t>(std::llround(s * 1e9))); }

api::Calibration sim_calibration() {
  api::Calibration c;
  c.camera = sim::default_camera_intrinsics();
  c.T_body_imu.translation() = Eigen::Vector3d(0.18, 0.0, 0.55);
  c.T_body_camera = c.T_body_imu;
  // Camera looking forward: z_cam = x_body, x_cam = -y_body, y_cam = -z_body.
  Eigen::Matrix3d R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  c.T_body_camera.linear() = R;
  return c;
}

api::Image random_texture(int w, int h, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> d(0, 255);
  auto data = std::make_shared<std::vector<std::uint8_t>>(static_cast<std::size_t>(w * h));
  // Blocks of 8 px, so that corners are trackable.
  std::vector<std::uint8_t> blocks(static_cast<std::size_t>((w / 8 + 1) * (h / 8 + 1)));
  for (auto& b : blocks) b = static_cast<std::uint8_t>(d(rng));
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) (*data)[y * w + x] = blocks[(y / 8) * (w / 8 + 1) + x / 8];
  }
  api::Image img;
  img.width = w;
  img.height = h;
  img.format = api::PixelFormat::kMono8;
  img.step = static_cast<std::size_t>(w);
  img.data = data;
  return img;
}

struct PipelineRun {
  std::vector<Estimate> estimates;
  std::vector<SlipEvent> slips;
  std::map<std::string, double> counters;  // System::counters() after finish()
};

// 5 s at rest: IMU with bias and noise, wheels still (or none), a static textured image.
PipelineRun run_still(const std::string& encoder_weight, bool wheels) {
  PipelineRun run;
  vio::ImsOptions o;
  o.encoder_weight = encoder_weight;
  o.synchronous = true;
  const api::Calibration calib = sim_calibration();
  auto sys = vio::create_ims_system(o, calib, [&](const Estimate& e) { run.estimates.push_back(e); });
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d bg(0.003, -0.002, 0.004), ba(0.02, -0.01, 0.03);
  const Eigen::Matrix3d R_world_imu = Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const api::Image image = random_texture(calib.camera.width, calib.camera.height, 3);
  const double T = 5.0;
  for (int k = 0; k <= static_cast<int>(T * 1000); ++k) {
    const double t = 1.0 + k * 0.001;
    if (k % 5 == 0) {
      api::ImuSample s;
      s.t = at(t);
      s.gyro_radps = bg + 0.003 * Eigen::Vector3d(n(rng), n(rng), n(rng));
      s.accel_mps2 = R_world_imu.transpose() * Eigen::Vector3d(0, 0, 9.81) + ba +
                     0.02 * Eigen::Vector3d(n(rng), n(rng), n(rng));
      sys->push(s);
    }
    if (wheels && k % 10 == 0) sys->push(api::WheelSample{at(t), 0.0, 0.0});
    if (k % 33 == 0) {
      api::ImageFrame f;
      f.t = at(t);
      f.color = image;
      sys->push(f);
    }
  }
  sys->finish();
  run.slips = sys->slip_events();
  return run;
}

void expect_no_motion(const PipelineRun& run) {
  ASSERT_GT(run.estimates.size(), 90u);
  const Eigen::Vector3d p0 = run.estimates.back().T_world_body.translation();
  double max_drift = 0.0;
  for (const auto& e : run.estimates) {
    ASSERT_TRUE(e.T_world_body.matrix().allFinite());
    ASSERT_TRUE(e.T_world_camera.matrix().allFinite());
    EXPECT_NE(e.state, TrackingState::kTracking) << "initialized without motion at " << e.t.seconds();
    // The held pose (from the first frame with an IMU interval on) stays put.
    if (e.state == TrackingState::kInitializing) {
      max_drift = std::max(max_drift, (e.T_world_body.translation() - p0).norm());
    }
    EXPECT_LT(e.v_world_body_mps.norm(), 0.01);
  }
  std::printf("held pose drift %.6f m over %zu estimates\n", max_drift, run.estimates.size());
  EXPECT_LE(max_drift, 0.01);
  EXPECT_EQ(run.estimates.back().state, TrackingState::kInitializing);
  EXPECT_TRUE(run.slips.empty());
}

TEST(ImsSystem, StillStreamWithWheelsGivesNoMotion) { expect_no_motion(run_still("slip", true)); }

TEST(ImsSystem, StillStreamWithoutWheelsGivesNoMotion) { expect_no_motion(run_still("off", false)); }

TEST(ImsSystem, RejectsUnknownEncoderWeight) {
  vio::ImsOptions o;
  o.encoder_weight = "sometimes";
  EXPECT_THROW(vio::create_ims_system(o, sim_calibration(), {}), std::invalid_argument);
}

// The real EuRoC sample (camera + IMU, no wheels, no depth): the MAV stands still for the whole
// 4.7 s with its motors running (gyro readings spread 0.27 rad/s, accelerometer 2.2 m/s^2
// within a frame): no initialization, no invented motion, no NaN.
TEST(ImsSystem, EurocStandStillIsNotMistakenForMotion) {
  const fs::path dir = fs::path(ROBOT_SHARED_DATA_DIR) / "euroc_V1_01_easy_micro";
  ASSERT_TRUE(fs::exists(dir)) << dir << " is not there (the shared EuRoC sample the other tests read too)";
  io::DatasetPlayer player(dir);
  vio::ImsOptions o;
  o.encoder_weight = "off";
  o.synchronous = true;
  o.imu_interval_mean = false;  // EuRoC's readings are instantaneous
  PipelineRun run;
  auto sys = vio::create_ims_system(o, player.calibration(), [&](const Estimate& e) { run.estimates.push_back(e); });
  while (auto sample = player.next()) std::visit([&](const auto& s) { sys->push(s); }, *sample);
  sys->finish();
  expect_no_motion(run);
}

// Records the first `duration_s` of in_ge_quad (with another initial gyro bias) into the temp
// folder `name`, once: a folder with an rgb.txt is taken as it is.
fs::path record_in_ge_quad(const std::string& name, double duration_s, std::optional<Eigen::Vector3d> gyro_bias) {
  const fs::path dir = fs::temp_directory_path() / name;
  if (fs::exists(dir / "rgb.txt")) return dir;
  sim::Scenario s = sim::make_scenario("in_ge_quad", {});
  s.duration_s = duration_s;
  if (gyro_bias) s.world_options.imu.initial_gyro_bias_radps = *gyro_bias;
  return sim::record_once(s, dir);
}

// Plays a recorded dataset through the pipeline (synchronous unless told); `mutate` may drop or
// alter samples.
template <typename Mutate>
PipelineRun play(const fs::path& dir, const std::string& encoder_weight, Mutate mutate, bool synchronous = true,
                 const std::function<void(vio::ImsOptions&)>& configure = {}) {
  PipelineRun r;
  io::DatasetPlayer player(dir);
  vio::ImsOptions o;
  o.encoder_weight = encoder_weight;
  o.synchronous = synchronous;
  if (configure) configure(o);
  auto sys = vio::create_ims_system(o, player.calibration(), [&](const Estimate& e) { r.estimates.push_back(e); });
  while (auto sample = player.next()) {
    if (!mutate(*sample)) continue;
    std::visit([&](const auto& s) { sys->push(s); }, *sample);
  }
  sys->finish();
  r.slips = sys->slip_events();
  r.counters = sys->counters();
  return r;
}

// The first 9 s of in_ge_quad (textured room; the robot stands still for ~2 s, then drives a
// straight 2.4 m leg), recorded once for the tests below. The sparse scenarios (in_sp_*) show
// the camera a bare floor, which would leave the visual factors untested.
class ImsSimulated : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { dir_ = record_in_ge_quad("robotd_ims_test_in_ge_quad", 9.0, std::nullopt); }

  template <typename Mutate>
  static PipelineRun run(const std::string& encoder_weight, Mutate mutate) {
    return play(dir_, encoder_weight, mutate);
  }
  static PipelineRun run(const std::string& encoder_weight) {
    return run(encoder_weight, [](io::Sample&) { return true; });
  }
  // Every sample, the slip weight, other options as `configure` sets them.
  static PipelineRun run_configured(const std::function<void(vio::ImsOptions&)>& configure) {
    return play(dir_, "slip", [](io::Sample&) { return true; }, true, configure);
  }

  static double ate_rmse(const PipelineRun& r, std::size_t* n_tracked) {
    std::vector<api::StampedPose> est;
    for (const auto& e : r.estimates) {
      if (e.state != TrackingState::kTracking && e.state != TrackingState::kLost) continue;
      api::StampedPose p;
      p.t = e.t;
      p.p = e.T_world_camera.translation();
      const Eigen::Quaterniond q(e.T_world_camera.linear());
      p.q_xyzw = Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
      est.push_back(p);
    }
    *n_tracked = est.size();
    const auto gt = io::read_tum_trajectory(dir_ / "groundtruth.txt");
    return eval::evaluate_ate(gt, est).error_m.rmse;
  }

  static double distance_travelled_m() {
    const auto gt = io::read_tum_trajectory(dir_ / "groundtruth.txt");
    double d = 0.0;
    for (std::size_t i = 1; i < gt.size(); ++i) d += (gt[i].p - gt[i - 1].p).norm();
    return d;
  }

  static inline fs::path dir_;
};

TEST_F(ImsSimulated, TracksTheSequenceWithinTheAteBound) {
  const PipelineRun r = run("slip");
  std::size_t tracked = 0;
  const double rmse = ate_rmse(r, &tracked);
  const double dist = distance_travelled_m();
  std::printf("ims slip: ATE RMSE %.4f m over %.2f m (%.2f %%), %zu of %zu frames tracked\n", rmse, dist,
              100.0 * rmse / dist, tracked, r.estimates.size());
  double points = 0.0;
  for (const auto& e : r.estimates) {
    ASSERT_TRUE(e.T_world_camera.matrix().allFinite());
    if (e.state == TrackingState::kTracking) points += e.features.point_matches;
  }
  // The robot stands still for ~2 s (kInitializing), then every frame is tracked, with points
  // in the window (the visual factors are in use).
  EXPECT_GT(tracked, r.estimates.size() * 7 / 10);
  EXPECT_GT(points / static_cast<double>(tracked), 30.0);
  // It started from the rest, and stats.json says so (pipeline_counters).
  EXPECT_EQ(r.counters.at("ims_init_method"), 1.0);
  EXPECT_EQ(r.counters.at("ims_init_attempts"), 0.0);
  // Measured 1.1 mm over 2.6 m (0.04 %; RelWithDebInfo, synchronous, seed 1; 2.4 mm before the
  // wheel increments and the level start, 1.4 mm before the window held its gauge and restarted
  // marginalized tracks, 2026-12-25). IMU + wheels alone drift ~1.4 cm over a comparable
  // in_sp_slip stretch; the bound, 0.4 % of the distance, fails if the visual part stops
  // helping or anything breaks.
  EXPECT_LT(rmse, 0.01);
}

// The robot stands on the simulator's level floor; the IMU's accelerometer bias (0.02, -0.015,
// 0.03 m/s^2) reads as a 2.5 mrad tilt at the rest, and on a straight leg nothing tells the two
// apart (the first turn does). The level start takes the bias out of the tilt.
TEST_F(ImsSimulated, TheLevelStartTakesTheAccelBiasOutOfTheTilt) {
  const auto gt = io::read_tum_trajectory(dir_ / "groundtruth_body.txt");
  const auto mean_tilt_error = [&](double level_sigma) {
    const PipelineRun r = run_configured([&](vio::ImsOptions& o) { o.level_start_sigma_rad = level_sigma; });
    double sum = 0.0;
    int n = 0;
    std::size_t g = 0;
    for (const auto& e : r.estimates) {
      if (e.state != TrackingState::kTracking) continue;
      while (g + 1 < gt.size() && gt[g + 1].t <= e.t) ++g;
      const Eigen::Vector3d up_est = e.T_world_body.linear() * Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d up_gt = geometry::to_isometry(gt[g]).linear() * Eigen::Vector3d::UnitZ();
      sum += std::acos(std::clamp(up_est.dot(up_gt), -1.0, 1.0));
      ++n;
    }
    EXPECT_GT(n, 150);
    return n > 0 ? sum / n : 1.0;
  };
  const double level = mean_tilt_error(3e-3), from_force = mean_tilt_error(0.0);
  std::printf("mean tilt error %.2f mrad with the level start, %.2f from the specific force alone\n",
              1e3 * level, 1e3 * from_force);
  // Measured (RelWithDebInfo, seed 1): 0.43 mrad with the level start, 2.82 without.
  EXPECT_LT(level, 0.8e-3);
  EXPECT_GT(from_force, 1.5e-3);  // the recording shows the bias at all
}

// The wheels' increments between window frames (their ticks add up to the whole path) against
// the velocity factor alone: the length of the straight leg.
TEST_F(ImsSimulated, TheWheelIncrementsCarryTheLengthOfTheLeg) {
  const auto gt = io::read_tum_trajectory(dir_ / "groundtruth_body.txt");
  const auto length_error = [&](double fraction) {
    const PipelineRun r = run_configured([&](vio::ImsOptions& o) { o.encoder_increment_fraction = fraction; });
    const Estimate* first = nullptr;
    for (const auto& e : r.estimates) {
      if (e.state == TrackingState::kTracking && !first) first = &e;
    }
    const Estimate& last = r.estimates.back();
    EXPECT_TRUE(first && last.state == TrackingState::kTracking);
    if (!first) return 1.0;
    const auto truth_at = [&](api::Time t) {  // interpolated: the truth is at 100 Hz, frames at 30
      std::size_t g = 0;
      while (g + 2 < gt.size() && gt[g + 1].t <= t) ++g;
      const double a = api::seconds_between(t, gt[g].t) / api::seconds_between(gt[g + 1].t, gt[g].t);
      return Eigen::Vector3d((1.0 - a) * gt[g].p + a * gt[g + 1].p);
    };
    const double est = (last.T_world_body.translation() - first->T_world_body.translation()).norm();
    const double truth = (truth_at(last.t) - truth_at(first->t)).norm();
    EXPECT_GT(truth, 1.5);
    return std::abs(est - truth);
  };
  const double with = length_error(2e-3), without = length_error(0.0);
  std::printf("leg length error %.2f mm with the wheel increments, %.2f mm without\n", 1e3 * with, 1e3 * without);
  // Measured (RelWithDebInfo, seed 1): 0.34 mm with the increments, 4.51 mm without (the
  // velocity factor at each frame: 2 cm/s, and the mean over the interval before the frame).
  EXPECT_LT(with, 1e-3);
  EXPECT_GT(without, 2e-3);  // the velocity factor alone leaves the length to the camera
}

TEST_F(ImsSimulated, BadInputIsReportedAndNeverGivesNaN) {
  int imu_count = 0, wheel_count = 0, frame_count = 0;
  const PipelineRun r = run("slip", [&](io::Sample& s) {
    if (auto* imu = std::get_if<api::ImuSample>(&s)) {
      ++imu_count;
      if (imu_count > 1000 && imu_count <= 1040) return false;  // a 0.2 s IMU gap at ~6 s
      if (imu_count == 1200) imu->t = imu->t + (-0.5);           // out of order
    } else if (auto* w = std::get_if<api::WheelSample>(&s)) {
      ++wheel_count;
      if (wheel_count == 700) w->left_rad += 500.0;              // an encoder jump
    } else if (auto* f = std::get_if<api::ImageFrame>(&s)) {
      ++frame_count;
      if (frame_count >= 220 && frame_count < 225) {              // black frames
        auto black = std::make_shared<std::vector<std::uint8_t>>(f->color.data->size(), 0);
        f->color.data = black;
        f->depth = api::Image{};
      }
    }
    return true;
  });
  std::uint32_t seen = 0;
  for (const auto& e : r.estimates) {
    ASSERT_TRUE(e.T_world_camera.matrix().allFinite()) << e.t.seconds();
    ASSERT_TRUE(e.v_world_body_mps.allFinite());
    seen |= e.issues;
  }
  EXPECT_TRUE(seen & kIssueImuGap);
  EXPECT_TRUE(seen & kIssueBadTimestamp);
  EXPECT_TRUE(seen & kIssueEncoderJump);
  EXPECT_TRUE(seen & kIssueBlackImage);
  // It keeps going: the last frames are tracked.
  EXPECT_EQ(r.estimates.back().state, TrackingState::kTracking);
  std::size_t tracked = 0;
  const double rmse = ate_rmse(r, &tracked);
  std::printf("ims with bad input: ATE RMSE %.4f m\n", rmse);
  EXPECT_LT(rmse, 0.02);  // measured 1.6 mm
}


// od_spacious's first 22 s (a rest, then a straight leg outdoors at 1.2 m/s) with an ideal IMU:
// the gyro bias is the simulator's initial one throughout, so the window's estimate of it must
// stay there. What it checks: the marginalization prior counts each measurement once. A track
// whose depth went into the prior and then went on from the next frame (VINS-Mono's way)
// counted its observations again in every later prior, and that prior held the bias about the
// vertical where the first seconds' noisy solves put it (docs/ims.md, "Marginalized tracks").
TEST(ImsOutdoor, TheGyroBiasAboutTheVerticalStaysOnTheTruthAlongAStraightLeg) {
  const fs::path dir = fs::temp_directory_path() / "robotd_ims_test_od_spacious_ideal_imu";
  sim::Scenario s = sim::make_scenario("od_spacious", {});
  s.duration_s = 22.0;
  s.world_options.imu.noise_enabled = false;
  const double true_bz = s.world_options.imu.initial_gyro_bias_radps.z();
  if (!fs::exists(dir / "rgb.txt")) sim::record_once(s, dir);
  const auto mean_bias_error = [&](bool restart) {
    io::DatasetPlayer player(dir);
    vio::ImsOptions o;
    o.synchronous = true;
    o.restart_marginalized_tracks = restart;
    double sum = 0.0;
    int n = 0;
    auto sys = vio::create_ims_system(o, player.calibration(), [&](const Estimate& e) {
      if (e.state != TrackingState::kTracking || e.t.seconds() < 8.0) return;
      sum += std::abs(e.gyro_bias_radps.z() - true_bz);
      ++n;
    });
    while (auto sample = player.next()) std::visit([&](const auto& x) { sys->push(x); }, *sample);
    sys->finish();
    EXPECT_GT(n, 300) << "too few tracked frames after 8 s";
    return n > 0 ? sum / n : 1.0;
  };
  const double restarted = mean_bias_error(true), counted_again = mean_bias_error(false);
  std::printf("od_spacious, ideal IMU, 8-22 s: mean |bz error| %.2e rad/s with tracks restarted, %.2e "
              "counted again\n", restarted, counted_again);
  // Measured (RelWithDebInfo, seed 1): 5.7e-5 rad/s with restarts, 4.1e-4 counted again (the
  // estimate at ~1.9e-3 against 1.5e-3: ~0.4 mrad/s of heading drift on a straight leg).
  EXPECT_LT(restarted, 1e-4);
  // The recording shows the problem at all (else the first bound proves nothing).
  EXPECT_GT(counted_again, 2.5e-4);
}

// A moving start: in_ge_quad's first 16 s recorded with a gyro bias 5x the simulator's default
// (sim::ImuModelOptions; its random walk moves it by ~1e-4 rad/s over the run), played from
// t = 8.5 s on, when the robot is 5.5 s into its first straight leg (0.4 m/s) and 2 s before
// the first corner. No rest is seen: the bias must come from the camera's rotations.
class ImsMovingStart : public ::testing::Test {
 protected:
  static inline const Eigen::Vector3d kTrueGyroBias{0.010, -0.006, 0.008};
  static constexpr double kCutS = 8.5;

  static void SetUpTestSuite() { dir_ = record_in_ge_quad("robotd_ims_test_in_ge_quad_moving", 16.0, kTrueGyroBias); }

  static PipelineRun run() {
    return play(dir_, "slip", [](const io::Sample& sample) {
      return std::visit([](const auto& x) { return x.t.seconds() >= kCutS; }, sample);
    });
  }

  static inline fs::path dir_;
};

TEST_F(ImsMovingStart, InitializesInMotionWithTheTrueGyroBias) {
  const PipelineRun r = run();
  const Estimate* first = nullptr;
  std::vector<api::StampedPose> est;
  for (const auto& e : r.estimates) {
    ASSERT_TRUE(e.T_world_camera.matrix().allFinite());
    EXPECT_FALSE(e.issues & kIssueInitBiasPrior) << "fell back to the prior bias at " << e.t.seconds();
    if (e.state != TrackingState::kTracking && e.state != TrackingState::kLost) continue;
    if (!first) first = &e;
    est.push_back(geometry::to_stamped_pose(e.t, e.T_world_camera));
  }
  ASSERT_NE(first, nullptr) << "never initialized";
  const double init_delay_s = first->t.seconds() - kCutS;
  const Eigen::Vector3d bias_first = first->gyro_bias_radps, bias_last = r.estimates.back().gyro_bias_radps;
  const auto gt = io::read_tum_trajectory(dir_ / "groundtruth.txt");
  const double rmse = eval::evaluate_ate(gt, est).error_m.rmse;
  std::printf("moving start: initialized %.2f s after the cut; gyro bias error %.2e rad/s at the first "
              "tracked frame (%.4f %.4f %.4f), %.2e at the end; ATE RMSE %.4f m over %zu frames\n",
              init_delay_s, (bias_first - kTrueGyroBias).norm(), bias_first.x(), bias_first.y(), bias_first.z(),
              (bias_last - kTrueGyroBias).norm(), rmse, est.size());
  // Measured (RelWithDebInfo, synchronous, seed 1): initialized 1.07 s after the cut (6 pairs
  // 20 px of translation parallax apart, ~0.17 s each), bias error 5.9e-4 rad/s at the first
  // tracked frame (the fit's own sigma: 7.1e-4 in its weakest direction), 2.7e-4 at the end,
  // ATE 4.0 mm (1.5e-4 and 2.6 mm before the window held its gauge, 2026-12-25; the first
  // frame's error now prints 1.1e-3, within its bound). The old one-frame moving start took the
  // bias as zero: an error of 0.014 rad/s, which the first bound rejects (the window then
  // corrects the bias within seconds on this textured room, so the ATE alone would not tell:
  // 2.9 mm with the zero bias).
  EXPECT_LT(init_delay_s, 1.5);
  // A moving start with the visual bias, after at least one full buffer's solve.
  EXPECT_EQ(r.counters.at("ims_init_method"), 2.0);
  EXPECT_GE(r.counters.at("ims_init_attempts"), 1.0);
  EXPECT_TRUE(r.counters.count("ims_init_pairs_rejected") && r.counters.count("ims_init_refused_bias") &&
              r.counters.count("ims_init_refused_alignment") && r.counters.count("ims_init_refused_slip"));
  EXPECT_LT((bias_first - kTrueGyroBias).norm(), 1.5e-3);
  EXPECT_LT((bias_last - kTrueGyroBias).norm(), 1e-3);
  EXPECT_LT(rmse, 0.01);
}

// With the window on its own thread, what the window finds (here: no tracks at a moving start,
// so it falls back to the prior gyro bias) still reaches the estimates, with the next frame's.
TEST_F(ImsMovingStart, WindowIssuesReachTheEstimatesWithTheWindowOnItsThread) {
  const PipelineRun r = play(
      dir_, "slip",
      [](io::Sample& sample) {
        if (auto* f = std::get_if<api::ImageFrame>(&sample)) {
          f->color.data = std::make_shared<std::vector<std::uint8_t>>(f->color.data->size(), 0);  // nothing to track
        }
        return std::visit([](const auto& x) { return x.t.seconds() >= kCutS; }, sample);
      },
      /*synchronous=*/false);
  int flagged = 0, tracked = 0;
  for (const auto& e : r.estimates) {
    ASSERT_TRUE(e.T_world_camera.matrix().allFinite());
    flagged += (e.issues & kIssueInitBiasPrior) ? 1 : 0;
    tracked += e.state == TrackingState::kTracking || e.state == TrackingState::kLost ? 1 : 0;
  }
  std::printf("moving start without tracks, threaded: %d estimates flagged init_bias_prior, %d placed\n", flagged,
              tracked);
  EXPECT_GE(flagged, 1);
  EXPECT_GT(tracked, 0);  // initialized on the fallback
}

}  // namespace
}  // namespace slam

namespace slam {
namespace {

using test::cover_frame;
using test::motion_across;

// A covered lens (slam_run --cover) on the 9 s in_ge_quad sequence, with loop closure: 1 s of
// black frames without depth while the robot drives its first leg, the IMU and wheels still
// counting. IMS must not claim tracking on them (lost: the IMU and wheels' prediction), and
// after the cover it must re-anchor on the keyframes seen before it within 1 s (relocalized,
// through the loop closer with its prediction as the prior), where the camera really is: the
// motion across the cover against the true one within 3 cm / 0.02 rad.
TEST(ImsCoveredLens, IsLostWhileCoveredThenRelocalizedWhereTheCameraIs) {
  const fs::path dir = record_in_ge_quad("robotd_ims_test_in_ge_quad", 9.0, std::nullopt);
  const double kFrom = 6.0, kTo = 7.0;  // s: the robot drives at 0.4 m/s from ~3 s on
  PipelineRun r;
  {
    io::DatasetPlayer player(dir);
    vio::ImsOptions o;
    o.synchronous = true;
    o.loop_closure = true;
    auto sys = vio::create_ims_system(o, player.calibration(), [&](const Estimate& e) { r.estimates.push_back(e); });
    while (auto sample = player.next()) {
      if (auto* f = std::get_if<api::ImageFrame>(&*sample); f && f->t.seconds() > kFrom && f->t.seconds() < kTo) {
        cover_frame(*f);
      }
      std::visit([&](const auto& s) { sys->push(s); }, *sample);
    }
    sys->finish();
  }
  const auto truth = io::read_tum_trajectory(dir / "groundtruth.txt");
  const Estimate* before = nullptr;
  const Estimate* relocalized = nullptr;
  int n_covered = 0;
  for (const auto& e : r.estimates) {
    ASSERT_TRUE(e.T_world_camera.matrix().allFinite());
    const double t = e.t.seconds();
    if (t <= kFrom && e.state == TrackingState::kTracking) before = &e;
    if (t > kFrom && t < kTo) {
      ++n_covered;
      EXPECT_NE(e.state, TrackingState::kTracking) << "tracking claimed on a covered frame at " << t;
      EXPECT_FALSE(e.relocalized) << t;
    }
    if (t >= kTo && e.relocalized && !relocalized) relocalized = &e;
  }
  ASSERT_GT(n_covered, 25);
  ASSERT_NE(before, nullptr) << "not tracking before the cover";
  ASSERT_NE(relocalized, nullptr) << "never relocalized after the cover";
  ASSERT_TRUE(relocalized->loop);
  // Re-anchored on a keyframe from before the cover, not on one of its own since.
  EXPECT_LE(relocalized->loop->match_t.seconds(), kFrom);
  const double latency = relocalized->t.seconds() - kTo;
  const auto [gt, err] = motion_across(truth, *before, *relocalized);
  std::printf("ims covered %.1f-%.1f s: relocalized %.3f s after (on the keyframe of %.2f s, %d inliers), motion "
              "across the cover %.2f m, off by %.4f m %.4f rad\n",
              kFrom, kTo, latency, relocalized->loop->match_t.seconds(), relocalized->loop->inliers,
              gt.translation().norm(), err.translation().norm(), Eigen::AngleAxisd(err.linear()).angle());
  EXPECT_LE(latency, 1.0);
  EXPECT_GT(gt.translation().norm(), 0.3);  // the robot did move while covered
  EXPECT_LT(err.translation().norm(), 0.03);
  EXPECT_LT(Eigen::AngleAxisd(err.linear()).angle(), 0.02);
  EXPECT_EQ(r.estimates.back().state, TrackingState::kTracking);
}

}  // namespace
}  // namespace slam
