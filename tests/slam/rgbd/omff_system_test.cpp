// The "omff" pipeline end to end on short sequences the sim library records here (a regular
// and a sparse room), and its handling of bad input. Local mapping runs synchronously, so the
// results are repeatable.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <variant>

#include "sim/recorder.hpp"
#include "sim/scenario.hpp"
#include "slam/eval/ate.hpp"
#include "slam/geometry/stamped_pose.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/trajectory.hpp"
#include "slam/rgbd/omff_system.hpp"
#include "slam/system.hpp"

#include "../covered_lens.hpp"

namespace slam {
namespace {

namespace fs = std::filesystem;

// Seconds recorded per scenario: long enough for several keyframes and a turn of the camera,
// short enough for the test's time budget.
constexpr double kSeconds = 5.0;

fs::path record(const std::string& scenario) {
  return sim::record_once(scenario, kSeconds, fs::temp_directory_path() / ("robotd_omff_test_" + scenario));
}

struct Result {
  std::vector<Estimate> estimates;
  std::size_t frames = 0;
};

// Which samples reach the engine: the camera alone, or with the wheels and the IMU.
enum class Input { kCameraOnly, kAll };

template <typename Mutate>
Result run(const fs::path& dir, const std::string& features, Input input, Mutate mutate) {
  Result r;
  io::DatasetPlayer player(dir);
  SystemOptions o;
  o.pipeline = "omff";
  o.features = features;
  o.synchronous = true;
  auto sys = create_system(o, player.calibration(), [&](const Estimate& e) { r.estimates.push_back(e); });
  while (auto sample = player.next()) {
    auto* frame = std::get_if<api::ImageFrame>(&*sample);
    if (!frame) {
      if (input == Input::kAll) std::visit([&](const auto& s) { sys->push(s); }, *sample);
      continue;
    }
    mutate(static_cast<int>(r.frames), *frame);
    ++r.frames;
    sys->push(*frame);
  }
  sys->finish();
  return r;
}
Result run(const fs::path& dir, const std::string& features, Input input = Input::kCameraOnly) {
  return run(dir, features, input, [](int, api::ImageFrame&) {});
}

double ate_rmse(const fs::path& dir, const Result& r) {
  std::vector<api::StampedPose> est;
  for (const auto& e : r.estimates) {
    if (e.state != TrackingState::kTracking && e.state != TrackingState::kLost) continue;
    if (!est.empty() && e.t <= est.back().t) continue;  // skipped frames repeat a pose
    api::StampedPose p;
    p.t = e.t;
    p.p = e.T_world_camera.translation();
    const Eigen::Quaterniond q(e.T_world_camera.linear());
    p.q_xyzw = Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
    est.push_back(p);
  }
  return eval::evaluate_ate(io::read_tum_trajectory(dir / "groundtruth.txt"), est).error_m.rmse;
}

std::size_t tracked(const Result& r) {
  std::size_t n = 0;
  for (const auto& e : r.estimates) n += e.state == TrackingState::kTracking ? 1 : 0;
  return n;
}

TEST(OmffSystem, RejectsAnUnknownFeatureSet) {
  SystemOptions o;
  o.pipeline = "omff";
  o.features = "points,walls";
  EXPECT_THROW(create_system(o, api::Calibration{}, {}), std::invalid_argument);
}

TEST(OmffSystem, TracksTheRegularRoomWithinTheAteBound) {
  const fs::path dir = record("in_ge_quad");
  const Result r = run(dir, "all");
  ASSERT_EQ(r.estimates.size(), r.frames);
  const double rmse = ate_rmse(dir, r);
  std::printf("omff all on %.0f s of in_ge_quad: ATE RMSE %.4f m, %zu/%zu tracked\n", kSeconds, rmse, tracked(r),
              r.frames);
  EXPECT_EQ(tracked(r), r.frames);  // initialized at the first frame, never lost
  EXPECT_LT(rmse, ATE_BOUND_REGULAR_M);
  int keyframes = 0;
  for (const auto& e : r.estimates) {
    ASSERT_TRUE(e.T_world_camera.matrix().allFinite());
    keyframes += e.keyframe ? 1 : 0;
    EXPECT_EQ(e.issues & ~static_cast<std::uint32_t>(kIssueFewFeatures), 0u) << e.t.seconds();
  }
  EXPECT_GE(keyframes, 2);
  // Per-stage timings come with every tracked frame.
  const auto& last = r.estimates.back();
  for (const char* stage : {"gray", "orb", "lines", "planes", "manhattan", "match", "pose_opt"}) {
    bool found = false;
    for (const auto& s : last.stages) found |= std::string(s.name) == stage;
    EXPECT_TRUE(found) << stage;
  }
  EXPECT_GT(last.features.points, 100);
  EXPECT_GT(last.features.point_matches, 50);
}

// The camera sees a bare floor: its plane fixes three directions, the wheel odometry the others.
TEST(OmffSystem, TracksTheSparseRoomWithAllFeaturesAndTheWheels) {
  const fs::path dir = record("in_sp_quad");
  const Result r = run(dir, "all", Input::kAll);
  ASSERT_EQ(r.estimates.size(), r.frames);
  const double rmse = ate_rmse(dir, r);
  std::printf("omff all + wheels on %.0f s of in_sp_quad: ATE RMSE %.4f m, %zu/%zu tracked\n", kSeconds, rmse,
              tracked(r), r.frames);
  EXPECT_EQ(tracked(r), r.frames);
  EXPECT_LT(rmse, ATE_BOUND_SPARSE_M);
  int with_planes = 0, wheel_aided = 0;
  for (const auto& e : r.estimates) {
    with_planes += e.features.plane_matches > 0 ? 1 : 0;
    wheel_aided += (e.issues & kIssueWheelAided) ? 1 : 0;
  }
  EXPECT_GT(with_planes, static_cast<int>(r.frames) / 2);
  EXPECT_GT(wheel_aided, static_cast<int>(r.frames) / 2);  // and says so
  // The points-only ablation has nothing to hold on to there, wheels or not.
  const Result points = run(dir, "points", Input::kAll);
  std::printf("omff points + wheels on %.0f s of in_sp_quad: %zu/%zu tracked\n", kSeconds, tracked(points),
              points.frames);
  EXPECT_LT(tracked(points), points.frames / 2);
}

// Without wheels the floor leaves the position along it free: those frames are lost, not
// "tracked" on the constant-velocity guess.
TEST(OmffSystem, DoesNotCallTheBareFloorTrackedFromTheCameraAlone) {
  const fs::path dir = record("in_sp_quad");
  const Result r = run(dir, "all", Input::kCameraOnly);
  ASSERT_EQ(r.estimates.size(), r.frames);
  std::printf("omff all, camera only, on %.0f s of in_sp_quad: %zu/%zu tracked\n", kSeconds, tracked(r), r.frames);
  EXPECT_LT(tracked(r), r.frames / 2);
  for (const auto& e : r.estimates) ASSERT_TRUE(e.T_world_camera.matrix().allFinite());
}

TEST(OmffSystem, BadFramesAreReportedAndTrackingContinues) {
  const fs::path dir = record("in_ge_quad");
  const int kBlack = 40, kNoDepth = 50, kBackwards = 60, kSmallDepth = 70;
  const Result r = run(dir, "all", Input::kCameraOnly, [&](int i, api::ImageFrame& f) {
    if (i == kBlack) {
      f.color.data = std::make_shared<std::vector<std::uint8_t>>(f.color.data->size(), 0);
    } else if (i == kNoDepth) {
      f.depth = api::Image{};
    } else if (i == kBackwards) {
      f.t = f.t + (-0.5);
    } else if (i == kSmallDepth) {
      api::Image d = f.depth;
      d.width /= 2;
      d.height /= 2;
      d.step = static_cast<std::size_t>(d.width) * 2;
      d.data = std::make_shared<std::vector<std::uint8_t>>(d.step * static_cast<std::size_t>(d.height), 0);
      f.depth = d;
    }
  });
  ASSERT_EQ(r.estimates.size(), r.frames);
  for (const auto& e : r.estimates) ASSERT_TRUE(e.T_world_camera.matrix().allFinite());
  EXPECT_TRUE(r.estimates[kBlack].issues & kIssueBlackImage);
  EXPECT_TRUE(r.estimates[kNoDepth].issues & kIssueNoDepth);
  EXPECT_EQ(r.estimates[kNoDepth].state, TrackingState::kTracking);  // points track without depth
  EXPECT_FALSE(r.estimates[kNoDepth].keyframe);
  EXPECT_TRUE(r.estimates[kBackwards].issues & kIssueBadTimestamp);
  EXPECT_TRUE(r.estimates[kSmallDepth].issues & kIssueSizeMismatch);
  EXPECT_EQ(r.estimates[kSmallDepth].state, TrackingState::kTracking);
  // Tracking resumes after the black frame and the rest of the run is tracked.
  for (std::size_t i = kBlack + 2; i < r.estimates.size(); ++i) {
    EXPECT_EQ(r.estimates[i].state, TrackingState::kTracking) << "frame " << i;
  }
  const double rmse = ate_rmse(dir, r);
  std::printf("omff all on in_ge_quad with bad frames: ATE RMSE %.4f m\n", rmse);
  EXPECT_LT(rmse, ATE_BOUND_REGULAR_M);
}

// With map points from depth only up to 1.5 m, the farther keypoints get theirs by
// triangulation between keyframes (the paper's Fig. 2); tracking stays within the bound.
TEST(OmffSystem, TriangulatesKeypointsBeyondTheCloseDepth) {
  const fs::path dir = record("in_ge_quad");
  const auto run_with = [&](bool triangulate, double* rmse, std::map<std::string, double>* counters) {
    io::DatasetPlayer player(dir);
    rgbd::OmffOptions o;
    o.synchronous = true;
    o.close_depth_m = 1.5;
    o.triangulate_points = triangulate;
    Result r;
    auto sys = rgbd::create_omff_system(o, player.calibration(), [&](const Estimate& e) { r.estimates.push_back(e); });
    while (auto sample = player.next()) {
      std::visit([&](const auto& s) { sys->push(s); }, *sample);
      r.frames += std::holds_alternative<api::ImageFrame>(*sample) ? 1 : 0;
    }
    sys->finish();
    *rmse = ate_rmse(dir, r);
    *counters = sys->counters();
    return tracked(r) == r.frames;
  };
  double with = 0.0, without = 0.0;
  std::map<std::string, double> c_with, c_without;
  EXPECT_TRUE(run_with(true, &with, &c_with));
  EXPECT_TRUE(run_with(false, &without, &c_without));
  std::printf("close depth 1.5 m: ATE %.4f m with triangulation (%.0f points triangulated, %.0f map points), "
              "%.4f m without (%.0f map points)\n",
              with, c_with["map_points_triangulated"], c_with["map_points"], without, c_without["map_points"]);
  EXPECT_GT(c_with["map_points_triangulated"], 30.0);  // 76 measured: ~3 s of motion, a few keyframes
  EXPECT_EQ(c_without["map_points_triangulated"], 0.0);
  EXPECT_LT(with, ATE_BOUND_REGULAR_M);
}

// Teleporting the camera back to its first view (frame 0 pushed again after 4 s of driving, no
// wheels): a kidnap with no prior. That view is the tiled floor alone (its PnP inliers all lie on
// one plane: 933 of them, none off it), whose texture repeats every 1.2 m, so a pose from it
// could as well be a tile away: relocalization must refuse it (the off-plane rule,
// docs/loop.md) and the frames stay lost, never tracked at a guessed place. (With a prior, the
// covered-lens test below, the same kind of view relocalizes.)
TEST(OmffSystem, AKidnapOntoAFloorOnlyViewStaysLost) {
  const fs::path dir = record("in_ge_quad");
  io::DatasetPlayer player(dir);
  std::vector<api::ImageFrame> frames;
  while (auto sample = player.next()) {
    if (auto* f = std::get_if<api::ImageFrame>(&*sample)) frames.push_back(*f);
  }
  ASSERT_GE(frames.size(), 125u);
  std::vector<Estimate> estimates;
  SystemOptions o;
  o.pipeline = "omff";
  o.synchronous = true;
  auto sys = create_system(o, player.calibration(), [&](const Estimate& e) { estimates.push_back(e); });
  for (int i = 0; i < 120; ++i) sys->push(frames[static_cast<std::size_t>(i)]);
  for (int k = 1; k <= 5; ++k) {
    api::ImageFrame again = frames[0];
    again.t = frames[119].t + 0.033 * k;
    sys->push(again);
  }
  sys->finish();
  ASSERT_EQ(estimates.size(), 125u);
  const double moved = (estimates[119].T_world_camera.translation()).norm();
  std::printf("camera moved %.2f m before the jump back\n", moved);
  ASSERT_GT(moved, 0.3);  // far enough for the prediction to fail
  EXPECT_EQ(estimates[119].state, TrackingState::kTracking);
  for (int i = 120; i < 125; ++i) {
    const Estimate& e = estimates[static_cast<std::size_t>(i)];
    EXPECT_EQ(e.state, TrackingState::kLost) << i;
    EXPECT_FALSE(e.relocalized) << i;
  }
}

}  // namespace
}  // namespace slam

namespace slam {
namespace {

using test::cover_frame;
using test::motion_across;

// Plays `dir` (all sensors, all features) with the lens covered on the frames strictly between
// from_s and to_s.
Result run_covered(const fs::path& dir, double from_s, double to_s) {
  return run(dir, "all", Input::kAll, [&](int, api::ImageFrame& f) {
    if (f.t.seconds() > from_s && f.t.seconds() < to_s) cover_frame(f);
  });
}

// A covered lens (slam_run --cover): 1 s of black frames with no valid depth while the robot
// drives on and the wheels and the IMU keep counting. OMFF must not claim tracking on them
// (lost, the wheels' prediction as the pose) and must re-anchor in its map within 1 s of the
// lens being free again, where the camera really is: the motion across the cover against the
// true one within 3 cm / 0.02 rad (a floor tile away would be 1.2 m).
TEST(OmffSystem, ACoveredLensIsLostThenRelocalizedWhereTheCameraIs) {
  const fs::path dir = record("in_ge_quad");
  const double kFrom = 3.3, kTo = 4.3;  // s; the robot drives at 0.4 m/s from ~2 s on
  const Result r = run_covered(dir, kFrom, kTo);
  ASSERT_EQ(r.estimates.size(), r.frames);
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
    }
    if (t >= kTo && e.relocalized && !relocalized) relocalized = &e;
  }
  ASSERT_GT(n_covered, 25);
  ASSERT_NE(before, nullptr) << "not tracking before the cover";
  ASSERT_NE(relocalized, nullptr) << "never relocalized after the cover";
  const double latency = relocalized->t.seconds() - kTo;
  const auto [gt, err] = motion_across(truth, *before, *relocalized);
  std::printf("omff covered %.1f-%.1f s: relocalized %.3f s after (a new keyframe there: %d), motion across the "
              "cover %.2f m, off by %.4f m %.4f rad\n",
              kFrom, kTo, latency, relocalized->keyframe ? 1 : 0, gt.translation().norm(), err.translation().norm(),
              Eigen::AngleAxisd(err.linear()).angle());
  EXPECT_LE(latency, 1.0);
  EXPECT_GT(gt.translation().norm(), 0.25);  // the robot did move while covered
  EXPECT_LT(err.translation().norm(), 0.03);
  EXPECT_LT(Eigen::AngleAxisd(err.linear()).angle(), 0.02);
  // And it tracks on to the end.
  EXPECT_EQ(r.estimates.back().state, TrackingState::kTracking);
}

}  // namespace
}  // namespace slam

namespace slam {
namespace {

// A cover from 50 to 59 s of in_ge_quad (3.6 m driven blind), freed as the robot comes back to
// its start (slam_bench --mode reloc's row): the loop closer verifies the place (PnP guided by
// the wheels' prior) but the map points there do not track from where the camera is (0.4-0.5 m
// behind the start's keyframes the floor's landmarks fall short of the inlier count). OMFF maps
// on from the verified pose: one estimate both relocalized and a new keyframe, within 1 s of the
// lens being free, where the camera really is in the map (its pose against the run's first one,
// where the map is: the 50 s of drift before the cover are not in it), and tracking from then on.
TEST(OmffSystem, MapsOnFromAPoseTheLoopCloserVerifiedWhenTheMapPointsDoNotTrack) {
  const fs::path dir = sim::record_once("in_ge_quad", 62.0, fs::temp_directory_path() / "robotd_omff_test_in_ge_quad_62s");
  const double kFrom = 50.0, kTo = 59.0;
  const Result r = run_covered(dir, kFrom, kTo);
  const auto truth = io::read_tum_trajectory(dir / "groundtruth.txt");
  const Estimate* first = nullptr;
  const Estimate* again = nullptr;
  std::size_t tracked_after = 0, frames_after = 0;
  for (const auto& e : r.estimates) {
    ASSERT_TRUE(e.T_world_camera.matrix().allFinite());
    const double t = e.t.seconds();
    if (!first && e.state == TrackingState::kTracking) first = &e;
    if (t > kFrom && t < kTo) {
      EXPECT_NE(e.state, TrackingState::kTracking) << t;
    }
    if (t >= kTo && e.state == TrackingState::kTracking && !again) again = &e;
    if (again) {
      ++frames_after;
      tracked_after += e.state == TrackingState::kTracking ? 1 : 0;
    }
  }
  ASSERT_NE(first, nullptr);
  ASSERT_NE(again, nullptr) << "never tracking after the cover";
  const auto [gt, err] = motion_across(truth, *first, *again);
  std::printf("omff covered %.1f-%.1f s: tracking %.3f s after (relocalized %d, new keyframe %d), %.2f m from the "
              "first pose, off by %.4f m %.4f rad; %zu of %zu frames tracked from then on\n",
              kFrom, kTo, again->t.seconds() - kTo, again->relocalized ? 1 : 0, again->keyframe ? 1 : 0,
              gt.translation().norm(), err.translation().norm(), Eigen::AngleAxisd(err.linear()).angle(),
              tracked_after, frames_after);
  EXPECT_LE(again->t.seconds() - kTo, 1.0);
  EXPECT_TRUE(again->relocalized);  // re-anchored in the old map, not mapping on from the wheels
  EXPECT_TRUE(again->keyframe);     // a new keyframe from the verified pose
  EXPECT_LT(err.translation().norm(), 0.03);
  EXPECT_LT(Eigen::AngleAxisd(err.linear()).angle(), 0.02);
  EXPECT_EQ(tracked_after, frames_after);
}

// A 3 s cover on in_ge_quad's first leg (1.2 m driven blind): the first view after it is too far
// from every keyframe's to relocalize (the floor's features do not match across that), so 1 s
// after the cover OMFF maps on from the wheels' prediction instead of standing lost: tracking
// again within 1.1 s of the cover, where the camera is (the motion across the cover within
// 3 cm / 0.02 rad), and to the end of the run.
TEST(OmffSystem, MapsOnFromTheWheelsWhenNoMappedPlaceIsInSightAfterACover) {
  const fs::path dir = sim::record_once("in_ge_quad", 9.0, fs::temp_directory_path() / "robotd_omff_test_in_ge_quad_9s");
  const double kFrom = 4.0, kTo = 7.0;
  const Result r = run_covered(dir, kFrom, kTo);
  const auto truth = io::read_tum_trajectory(dir / "groundtruth.txt");
  const Estimate* before = nullptr;
  const Estimate* again = nullptr;
  for (const auto& e : r.estimates) {
    const double t = e.t.seconds();
    if (t <= kFrom && e.state == TrackingState::kTracking) before = &e;
    if (t > kFrom && t < kTo) {
      EXPECT_NE(e.state, TrackingState::kTracking) << t;
    }
    if (t >= kTo && e.state == TrackingState::kTracking && !again) again = &e;
  }
  ASSERT_NE(before, nullptr);
  ASSERT_NE(again, nullptr) << "never tracking after the cover";
  const auto [gt, err] = motion_across(truth, *before, *again);
  std::printf("omff covered %.1f-%.1f s: tracking %.3f s after (relocalized %d, keyframe %d), motion %.2f m, off by "
              "%.4f m %.4f rad\n",
              kFrom, kTo, again->t.seconds() - kTo, again->relocalized ? 1 : 0, again->keyframe ? 1 : 0,
              gt.translation().norm(), err.translation().norm(), Eigen::AngleAxisd(err.linear()).angle());
  EXPECT_LE(again->t.seconds() - kTo, 1.1);
  EXPECT_GT(gt.translation().norm(), 1.0);
  EXPECT_LT(err.translation().norm(), 0.03);
  EXPECT_LT(Eigen::AngleAxisd(err.linear()).angle(), 0.02);
  EXPECT_EQ(r.estimates.back().state, TrackingState::kTracking);
}

}  // namespace
}  // namespace slam

namespace slam {
namespace {

// The loop closer gets a frame at least every second while OMFF tracks, a map keyframe or not:
// in_ge_quad's robot stands still for its first ~2 s, when OMFF makes no keyframe after the
// first, and a robot standing at the place it came back to would otherwise give that place no
// chance to be recognized.
TEST(OmffSystem, TheLoopCloserGetsAFrameEverySecondWhileTheRobotStands) {
  const fs::path dir = record("in_ge_quad");
  io::DatasetPlayer player(dir);
  SystemOptions o;
  o.pipeline = "omff";
  o.synchronous = true;
  std::vector<Estimate> estimates;
  auto sys = create_system(o, player.calibration(), [&](const Estimate& e) { estimates.push_back(e); });
  while (auto sample = player.next()) std::visit([&](const auto& s) { sys->push(s); }, *sample);
  sys->finish();
  const auto truth = io::read_tum_trajectory(dir / "groundtruth.txt");
  // The standing time: until the camera has moved 1 cm.
  double start_moving_s = 0.0;
  for (const auto& p : truth) {
    start_moving_s = p.t.seconds();
    if ((p.p - truth.front().p).norm() > 0.01) break;
  }
  std::size_t map_keyframes_standing = 0, tracked_standing = 0;
  for (const auto& e : estimates) {
    if (e.t.seconds() >= start_moving_s) break;
    map_keyframes_standing += e.keyframe ? 1 : 0;
    tracked_standing += e.state == TrackingState::kTracking ? 1 : 0;
  }
  const auto c = sys->counters();
  std::printf("stood %.2f s: %zu map keyframes then, %zu tracked; run: %.0f map keyframes, %.0f loop keyframes\n",
              start_moving_s - truth.front().t.seconds(), map_keyframes_standing, tracked_standing,
              c.at("map_keyframes"), c.at("loop_keyframes"));
  ASSERT_GE(start_moving_s - estimates.front().t.seconds(), 1.5);  // the recording starts standing
  ASSERT_EQ(map_keyframes_standing, 1u);  // only the first: OMFF maps nothing new while standing
  // One frame at least for every second of the run on top of the map keyframes' share.
  std::size_t map_keyframes_made = 0;
  for (const auto& e : estimates) map_keyframes_made += e.keyframe ? 1 : 0;
  const double run_s = estimates.back().t.seconds() - estimates.front().t.seconds();
  EXPECT_GE(c.at("loop_keyframes"), static_cast<double>(map_keyframes_made) + std::floor(start_moving_s -
                                                                                          estimates.front().t.seconds()));
  EXPECT_LE(c.at("loop_keyframes"), static_cast<double>(map_keyframes_made) + std::ceil(run_s));
}

}  // namespace
}  // namespace slam
