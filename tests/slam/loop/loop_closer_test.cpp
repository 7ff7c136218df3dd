// The loop closer: a drifted second pass over a recorded place is corrected by the loops it
// finds (ATE lower with loops than without); relocalization re-anchors a frame; the map file
// round-trips (also saved while keyframes come in) and every kind of bad file is a clear error
// that changes nothing.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "sim/recorder.hpp"
#include "slam/loop/loop_closer.hpp"
#include "slam/loop/testing/dataset_keyframes.hpp"

namespace slam::loop {
namespace {

namespace fs = std::filesystem;

std::vector<std::uint8_t> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void write_bytes(const fs::path& p, const std::vector<std::uint8_t>& b) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

api::Calibration calibration_for(const api::CameraIntrinsics& camera) {
  api::Calibration c;
  c.camera = camera;
  c.T_body_camera = Eigen::Isometry3d::Identity();  // keyframe poses are camera poses
  return c;
}

// The drift of a made-up odometry after k keyframes: a slow sideways creep and heading error.
Eigen::Isometry3d drift(int k) {
  Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
  D.linear() = Eigen::AngleAxisd(0.0015 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  D.translation() = Eigen::Vector3d(0.003 * k, 0.002 * k, 0.0);
  return D;
}

struct Pass {
  std::vector<LoopKeyFrame> keyframes;  // true poses
  api::CameraIntrinsics camera;
};

Pass read_pass(int offset, double dt_s) {
  const fs::path dir = sim::record_once("in_ge_quad", 4.0, fs::temp_directory_path() / "robotd_loop_test_in_ge_quad");
  Pass pass;
  testing::DatasetKeyFrameOptions o;
  o.offset = offset;
  o.stride = 6;
  pass.camera = testing::for_each_dataset_keyframe(dir, o, [&](const testing::DatasetKeyFrame& k) {
    LoopKeyFrame kf = k.keyframe;
    kf.t = api::Time::from_ns(kf.t.ns() + static_cast<std::int64_t>(dt_s * 1e9));
    pass.keyframes.push_back(std::move(kf));
  });
  return pass;
}

class LoopCloserOnSim : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    first_ = new Pass(read_pass(0, 0.0));
    second_ = new Pass(read_pass(3, 100.0));  // the same place 100 s later, 0.1 s apart
  }
  static void TearDownTestSuite() {
    delete first_;
    delete second_;
  }
  static Pass* first_;
  static Pass* second_;
};
Pass* LoopCloserOnSim::first_ = nullptr;
Pass* LoopCloserOnSim::second_ = nullptr;

LoopCloserOptions synchronous() {
  LoopCloserOptions o;
  o.synchronous = true;
  return o;
}

// Both passes through a closer, with the made-up drift growing along them; the drifted estimate
// of each keyframe and the closer's last correction.
struct PassRun {
  std::vector<api::Time> t;
  std::vector<Eigen::Isometry3d> truth, drifted;
  std::shared_ptr<const LoopCorrection> last;
  std::size_t corrections = 0;
  LoopCloserStats stats;
};

PassRun run_passes(const Pass& first, const Pass& second, LoopCloser* closer) {
  PassRun run;
  int k = 0;
  for (const Pass* pass : {&first, &second}) {
    for (const LoopKeyFrame& kf : pass->keyframes) {
      LoopKeyFrameInput in;
      in.t = kf.t;
      in.T_world_camera = drift(k++) * kf.T_world_camera;
      in.features = kf.features;
      run.t.push_back(kf.t);
      run.truth.push_back(kf.T_world_camera);
      run.drifted.push_back(in.T_world_camera);
      closer->add_keyframe(std::move(in));
      if (auto c = closer->take_correction()) {
        run.last = c;
        ++run.corrections;
      }
    }
  }
  closer->finish();
  run.stats = closer->stats();
  return run;
}

double rmse(const std::vector<Eigen::Isometry3d>& a, const std::vector<Eigen::Isometry3d>& b, std::size_t from) {
  double sum = 0.0;
  for (std::size_t i = from; i < a.size(); ++i) sum += (a[i].translation() - b[i].translation()).squaredNorm();
  return std::sqrt(sum / static_cast<double>(a.size() - from));
}

TEST_F(LoopCloserOnSim, LoopsLowerTheAteOfADriftedSecondPass) {
  LoopCloser closer(shared_default_vocabulary(), calibration_for(first_->camera), synchronous());
  const PassRun run = run_passes(*first_, *second_, &closer);
  ASSERT_GE(run.stats.loops_accepted, 1u);
  ASSERT_TRUE(run.last);
  EXPECT_EQ(run.last->kind, LoopCorrection::Kind::kLoop);
  // Every keyframe up to the one that found the last loop (later ones take T_world_odom).
  EXPECT_GE(run.last->keyframes.size(), first_->keyframes.size() + 3);
  // The corrected trajectory, as a consumer redraws it from the event.
  std::vector<Eigen::Isometry3d> corrected;
  for (std::size_t i = 0; i < run.t.size(); ++i) {
    corrected.push_back(apply_loop_correction(*run.last, run.t[i], run.drifted[i], Eigen::Isometry3d::Identity()));
  }
  const std::size_t second_start = first_->keyframes.size();
  const double without = rmse(run.drifted, run.truth, second_start);
  const double with = rmse(corrected, run.truth, second_start);
  EXPECT_GT(without, 0.08);  // the drift is there to correct
  EXPECT_LT(with, 0.7 * without) << "ATE of the second pass: " << with << " m with loops, " << without << " without, "
                                 << run.stats.loops_accepted << " loops";
  // The live correction is the newest keyframe's.
  const Eigen::Isometry3d live = closer.correction();
  EXPECT_TRUE(live.isApprox(run.last->keyframes.back().second, 1e-9));
}

TEST_F(LoopCloserOnSim, TheFirstPassAloneClosesNoLoop) {
  LoopCloser closer(shared_default_vocabulary(), calibration_for(first_->camera), synchronous());
  const PassRun run = run_passes(*first_, Pass{}, &closer);
  EXPECT_EQ(run.stats.loops_accepted, 0u);
  EXPECT_EQ(run.corrections, 0u);
  EXPECT_TRUE(closer.correction().isApprox(Eigen::Isometry3d::Identity()));
}

// A made-up scene with depth structure (points in a box, not on one plane), seen by cameras
// driving along x: every point has its own descriptor, seen with a few bits flipped.
struct Scene {
  std::vector<Eigen::Vector3d> points;  // world
  std::vector<Descriptor> descriptors;
  api::CameraIntrinsics camera;
  bool planar = false;

  explicit Scene(bool on_one_plane) : planar(on_one_plane) {
    camera.width = 640;
    camera.height = 480;
    camera.fx = camera.fy = 500.0;
    camera.cx = 320.0;
    camera.cy = 240.0;
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> x(-3.0, 6.0), y(-1.5, 1.5), z(2.0, 6.0);
    for (int i = 0; i < 1500; ++i) {
      // The plane: z = 4 m in front of the cameras (a wall; the floor case is the same).
      points.emplace_back(x(rng), y(rng), planar ? 4.0 : z(rng));
      Descriptor d;
      for (auto& b : d) b = static_cast<std::uint8_t>(rng());
      descriptors.push_back(d);
    }
  }
  static Eigen::Isometry3d pose(double x_m) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();  // camera looking along world z
    T.translation() = Eigen::Vector3d(x_m, 0.0, 0.0);
    return T;
  }
  std::shared_ptr<const map::FrameFeatures> view(const Eigen::Isometry3d& T_world_camera, unsigned seed) const {
    auto f = std::make_shared<map::FrameFeatures>();
    std::mt19937 rng(seed);
    const Eigen::Isometry3d T_cw = T_world_camera.inverse();
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d p = T_cw * points[i];
      if (p.z() < 0.5) continue;
      const Eigen::Vector2d uv(camera.fx * p.x() / p.z() + camera.cx, camera.fy * p.y() / p.z() + camera.cy);
      if (uv.x() < 0 || uv.y() < 0 || uv.x() >= camera.width || uv.y() >= camera.height) continue;
      map::KeyPointObs o;
      o.uv_px = uv;
      o.depth_m = p.z();
      f->points.push_back(o);
      Descriptor d = descriptors[i];
      for (int k = 0; k < 3; ++k) d[rng() % 32] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
      f->point_descriptors.push_back(d);
      if (f->points.size() >= 1000) break;
    }
    return f;
  }
  // Keyframes every 0.2 m from x = 0, stamps from t0 (s).
  void drive(LoopCloser* closer, int n, double t0_s, const Eigen::Isometry3d& T_run_world = Eigen::Isometry3d::Identity(),
             std::shared_ptr<const LoopCorrection>* first_event = nullptr) const {
    for (int k = 0; k < n; ++k) {
      LoopKeyFrameInput in;
      in.t = api::Time::from_seconds(t0_s + 0.5 * k);
      in.T_world_camera = T_run_world * pose(0.2 * k);
      in.features = view(pose(0.2 * k), static_cast<unsigned>(k));
      closer->add_keyframe(std::move(in));
      if (first_event && !*first_event) *first_event = closer->take_correction();
    }
  }
};

TEST(LoopCloserRelocalization, PutsALostFrameWhereItIsAndMovesTheCorrection) {
  const Scene scene(false);
  LoopCloser closer(shared_default_vocabulary(), calibration_for(scene.camera), synchronous());
  const Eigen::Isometry3d truth = Scene::pose(0.5);
  const auto lost = scene.view(truth, 99);
  EXPECT_FALSE(closer.relocalize(api::Time::from_seconds(30.0), lost)) << "an empty database relocalizes nothing";
  scene.drive(&closer, 25, 1.0);
  const auto found = closer.relocalize(api::Time::from_seconds(30.0), lost);
  ASSERT_TRUE(found);
  EXPECT_LT((found->T_world_camera.translation() - truth.translation()).norm(), 0.02);
  // Accepted while the pipeline believes it is 2 m away: the correction moves it back.
  Eigen::Isometry3d believed = truth;
  believed.translation() += Eigen::Vector3d(2.0, 0.0, 0.0);
  closer.accept_relocalization(*found, api::Time::from_seconds(30.0), believed);
  const auto event = closer.take_correction();
  ASSERT_TRUE(event);
  EXPECT_EQ(event->kind, LoopCorrection::Kind::kRelocalization);
  EXPECT_LT(((closer.correction() * believed).translation() - truth.translation()).norm(), 0.02);
  EXPECT_EQ(closer.stats().relocalizations, 1u);
}

TEST(LoopCloserRelocalization, AViewOfOnePlaneOnlyNeedsAPrior) {
  // All inliers on one plane fix the pose only up to the symmetries of its texture (tiles
  // repeat): no relocalization, however many inliers.
  const Scene scene(true);
  LoopCloser closer(shared_default_vocabulary(), calibration_for(scene.camera), synchronous());
  scene.drive(&closer, 25, 1.0);
  EXPECT_FALSE(closer.relocalize(api::Time::from_seconds(30.0), scene.view(Scene::pose(0.5), 99)));
  // With a prior (the wheels carried the pose through the loss) the plane will do: only places
  // near the prior count, so a look-alike further away cannot win.
  Eigen::Isometry3d prior = Scene::pose(0.5);
  prior.translation() += Eigen::Vector3d(0.15, 0.05, 0.0);
  const auto found = closer.relocalize(api::Time::from_seconds(30.0), scene.view(Scene::pose(0.5), 99), prior);
  ASSERT_TRUE(found);
  EXPECT_LT((found->T_world_camera.translation() - Scene::pose(0.5).translation()).norm(), 0.02);
  prior.translation() += Eigen::Vector3d(1.0, 0.0, 0.0);  // 1.15 m off: nothing near it matches
  EXPECT_FALSE(closer.relocalize(api::Time::from_seconds(30.0), scene.view(Scene::pose(0.5), 99), prior));
}

// A probe after a loss (relocalize_async with match_before, as IMS sends while it tracks on
// from its prediction) searches only the keyframes stamped before the loss: the ones made since,
// at the pose carried through it, would match the view best and re-anchor it on itself.
TEST(LoopCloserRelocalization, AProbeSearchesOnlyTheKeyframesBeforeTheLoss) {
  const Scene scene(false);
  const auto probe_matches = [&](std::optional<api::Time> match_before) {
    LoopCloser closer(shared_default_vocabulary(), calibration_for(scene.camera), synchronous());
    scene.drive(&closer, 10, 1.0);  // x 0-1.8 m, t 1-5.5 s: before the loss
    for (int k = 0; k < 5; ++k) {   // x 2.0-2.8 m, t 20-22 s: since
      LoopKeyFrameInput in;
      in.t = api::Time::from_seconds(20.0 + 0.5 * k);
      in.T_world_camera = Scene::pose(2.0 + 0.2 * k);
      in.features = scene.view(Scene::pose(2.0 + 0.2 * k), 50u + static_cast<unsigned>(k));
      closer.add_keyframe(std::move(in));
    }
    while (closer.take_correction()) {
    }
    LoopKeyFrameInput p;
    p.t = api::Time::from_seconds(23.0);
    p.T_world_camera = Scene::pose(2.6);
    p.features = scene.view(Scene::pose(2.6), 99);
    p.match_before = match_before;
    closer.relocalize_async(std::move(p));
    const auto event = closer.take_correction();
    return event ? std::optional<double>(event->match_t.seconds()) : std::nullopt;
  };
  const auto any = probe_matches(std::nullopt);
  ASSERT_TRUE(any);
  EXPECT_GE(*any, 20.0) << "the nearest keyframe, made after the loss, matches best";
  const auto before = probe_matches(api::Time::from_seconds(10.0));
  ASSERT_TRUE(before) << "the keyframes of before the loss see the place too";
  EXPECT_LT(*before, 10.0);
}

TEST(LoopCloserRelocalization, ARestartedRunLocalizesInTheSavedMap) {
  const Scene scene(false);
  const fs::path file = fs::temp_directory_path() / ("robotd_loop_closer_map_" + std::to_string(::getpid()) + ".map");
  {
    LoopCloser closer(shared_default_vocabulary(), calibration_for(scene.camera), synchronous());
    scene.drive(&closer, 25, 1.0);
    closer.save_map(file);
  }
  LoopCloser closer(shared_default_vocabulary(), calibration_for(scene.camera), synchronous());
  closer.load_map(file);
  fs::remove(file);
  EXPECT_FALSE(closer.stats().localized_in_map);
  // The restarted run estimates in its own frame, turned and moved from the map's, on its own
  // clock (which starts again at 1 s).
  Eigen::Isometry3d T_run_map = Eigen::Isometry3d::Identity();
  T_run_map.linear() = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_run_map.translation() = Eigen::Vector3d(3.0, -2.0, 0.0);
  std::shared_ptr<const LoopCorrection> localized;
  scene.drive(&closer, 5, 1.0, T_run_map, &localized);
  ASSERT_TRUE(localized) << "never localized in the loaded map";
  EXPECT_EQ(localized->kind, LoopCorrection::Kind::kMapLocalized);
  EXPECT_TRUE(closer.stats().localized_in_map);
  // Published poses are now in the map's frame.
  const Eigen::Isometry3d in_map = closer.correction() * T_run_map * Scene::pose(0.8);
  EXPECT_LT((in_map.translation() - Scene::pose(0.8).translation()).norm(), 0.02);
  EXPECT_LT(Eigen::AngleAxisd(in_map.linear()).angle(), 0.01);
}

// --- the map file --------------------------------------------------------------------------

class LoopCloserMap : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("robotd_loop_map_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    camera_.width = 640;
    camera_.height = 480;
    camera_.fx = camera_.fy = 500.0;
    camera_.cx = 320.0;
    camera_.cy = 240.0;
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Keyframe k of a made-up run: random ORB-like features, along a line.
  static LoopKeyFrameInput made_up_keyframe(std::mt19937& rng, int k) {
    std::uniform_real_distribution<double> u(0.0, 639.0), v(0.0, 479.0), z(0.5, 5.0);
    auto f = std::make_shared<map::FrameFeatures>();
    for (int i = 0; i < 200; ++i) {
      map::KeyPointObs o;
      o.uv_px = Eigen::Vector2d(u(rng), v(rng));
      o.depth_m = i % 5 == 0 ? 0.0 : z(rng);
      o.octave = i % 8;
      o.scale = std::pow(1.2, o.octave);
      f->points.push_back(o);
      map::Descriptor d;
      for (auto& b : d) b = static_cast<std::uint8_t>(rng());
      f->point_descriptors.push_back(d);
    }
    LoopKeyFrameInput in;
    in.t = api::Time::from_seconds(1.0 + 0.5 * k);
    in.T_world_camera.translation() = Eigen::Vector3d(0.3 * k, 0.0, 0.0);
    in.features = std::move(f);
    return in;
  }

  // A closer fed with `n` keyframes of random ORB-like features along a line.
  std::unique_ptr<LoopCloser> made_up_run(int n) {
    auto closer = std::make_unique<LoopCloser>(shared_default_vocabulary(), calibration_for(camera_), synchronous());
    std::mt19937 rng(7);
    for (int k = 0; k < n; ++k) closer->add_keyframe(made_up_keyframe(rng, k));
    closer->finish();
    return closer;
  }

  fs::path dir_;
  api::CameraIntrinsics camera_;
};

TEST_F(LoopCloserMap, SaveLoadSaveGivesTheSameFile) {
  made_up_run(30)->save_map(dir_ / "a.map");
  LoopCloser loaded(shared_default_vocabulary(), calibration_for(camera_), synchronous());
  loaded.load_map(dir_ / "a.map");
  EXPECT_EQ(loaded.stats().map_keyframes, 30u);
  EXPECT_FALSE(loaded.stats().localized_in_map);
  loaded.save_map(dir_ / "b.map");
  const auto a = read_bytes(dir_ / "a.map");
  EXPECT_GT(a.size(), 30u * 200u * 40u);
  EXPECT_EQ(a, read_bytes(dir_ / "b.map"));
}

// save_map() from another thread while the tracking thread adds keyframes and the loop thread
// works on them: each file is a map that loads (with the keyframes its save reported, never fewer
// than the save before) and saves again to the same bytes; the first save is taken half-way
// through the run, the last one after finish() has every keyframe.
TEST_F(LoopCloserMap, AMapSavedWhileKeyframesComeInLoads) {
  LoopCloserOptions o;  // the loop thread runs
  o.queue_capacity = 1000;  // none dropped: the final count is known
  LoopCloser closer(shared_default_vocabulary(), calibration_for(camera_), o);
  constexpr int kKeyframes = 40;
  std::mutex mutex;
  std::condition_variable changed;
  int added = 0;
  bool first_saved = false;
  std::thread tracking([&] {
    std::mt19937 rng(11);
    for (int k = 0; k < kKeyframes; ++k) {
      if (k == kKeyframes / 2) {  // half-way: wait until the first save is out
        std::unique_lock<std::mutex> lock(mutex);
        changed.wait(lock, [&] { return first_saved; });
      }
      closer.add_keyframe(made_up_keyframe(rng, k));
      std::lock_guard<std::mutex> lock(mutex);
      ++added;
      changed.notify_all();
    }
  });
  std::vector<MapSaveSummary> saves;
  for (int i = 0; i < 6; ++i) {
    {
      std::unique_lock<std::mutex> lock(mutex);
      changed.wait(lock, [&] { return added >= (i + 1) * kKeyframes / 8; });
    }
    saves.push_back(closer.save_map(dir_ / ("live" + std::to_string(i) + ".map")));
    if (i == 0) {
      std::lock_guard<std::mutex> lock(mutex);
      first_saved = true;
      changed.notify_all();
    }
  }
  tracking.join();
  closer.finish();
  saves.push_back(closer.save_map(dir_ / "final.map"));
  ASSERT_EQ(saves.size(), 7u);
  EXPECT_LE(saves.front().keyframes, static_cast<std::size_t>(kKeyframes / 2)) << "the first save was not half-way";
  EXPECT_EQ(saves.back().keyframes, static_cast<std::size_t>(kKeyframes));
  EXPECT_EQ(closer.stats().map_saves, 7u);
  EXPECT_EQ(closer.stats().map_saved_keyframes, static_cast<std::size_t>(kKeyframes));
  EXPECT_EQ(closer.stats().nodes, static_cast<std::size_t>(kKeyframes));
  for (std::size_t i = 0; i < saves.size(); ++i) {
    const fs::path file = dir_ / (i + 1 < saves.size() ? "live" + std::to_string(i) + ".map" : std::string("final.map"));
    SCOPED_TRACE(file.string());
    if (i > 0) {
      EXPECT_GE(saves[i].keyframes, saves[i - 1].keyframes);
    }
    EXPECT_EQ(saves[i].bytes, fs::file_size(file));
    EXPECT_FALSE(fs::exists(file.string() + ".tmp"));
    if (saves[i].keyframes > 1) {
      EXPECT_GE(saves[i].edges, saves[i].keyframes - 1);  // sequential edges
    }
    LoopCloser loaded(shared_default_vocabulary(), calibration_for(camera_), synchronous());
    ASSERT_NO_THROW(loaded.load_map(file));
    EXPECT_EQ(loaded.stats().map_keyframes, saves[i].keyframes);
    const fs::path again = dir_ / "again.map";
    loaded.save_map(again);
    EXPECT_EQ(read_bytes(again), read_bytes(file));
  }
}

TEST_F(LoopCloserMap, BadFilesAreClearErrorsAndChangeNothing) {
  made_up_run(10)->save_map(dir_ / "good.map");
  const auto good = read_bytes(dir_ / "good.map");
  const auto expect_error = [&](const std::vector<std::uint8_t>& bytes, const std::string& what) {
    write_bytes(dir_ / "bad.map", bytes);
    LoopCloser closer(shared_default_vocabulary(), calibration_for(camera_), synchronous());
    try {
      closer.load_map(dir_ / "bad.map");
      ADD_FAILURE() << "loaded a map that is " << what;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.map"), std::string::npos) << e.what();
    }
    EXPECT_EQ(closer.stats().map_keyframes, 0u);
  };
  expect_error({}, "not a robotd map file");
  auto other_version = good;
  other_version[8] = 2;
  expect_error(other_version, "format version 2");
  for (std::size_t cut : {std::size_t{20}, std::size_t{200}, good.size() / 2, good.size() - 9}) {
    expect_error(std::vector<std::uint8_t>(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(cut)), "truncated");
  }
  auto flipped = good;
  flipped[good.size() / 2] ^= 0x10;
  write_bytes(dir_ / "bad.map", flipped);
  {
    LoopCloser closer(shared_default_vocabulary(), calibration_for(camera_), synchronous());
    EXPECT_THROW(closer.load_map(dir_ / "bad.map"), std::runtime_error);  // corrupt field or checksum
  }
  auto longer = good;
  longer.insert(longer.end() - 8, 3, 0);
  expect_error(longer, "after the last edge");

  // Another camera, and another vocabulary.
  api::CameraIntrinsics other = camera_;
  other.fx = 600.0;
  LoopCloser wrong_camera(shared_default_vocabulary(), calibration_for(other), synchronous());
  EXPECT_THROW(wrong_camera.load_map(dir_ / "good.map"), std::runtime_error);
  std::vector<std::vector<Descriptor>> images(3);
  std::mt19937 rng(3);
  for (auto& image : images) {
    for (int i = 0; i < 50; ++i) {
      Descriptor d;
      for (auto& b : d) b = static_cast<std::uint8_t>(rng());
      image.push_back(d);
    }
  }
  VocabularyTrainingOptions vo;
  vo.levels = 2;
  auto tiny = std::make_shared<const Vocabulary>(Vocabulary::train(images, vo));
  LoopCloser wrong_vocabulary(tiny, calibration_for(camera_), synchronous());
  try {
    wrong_vocabulary.load_map(dir_ / "good.map");
    ADD_FAILURE() << "loaded a map made with another vocabulary";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("another vocabulary"), std::string::npos) << e.what();
  }
  // Only before the first keyframe.
  auto used = made_up_run(2);
  EXPECT_THROW(used->load_map(dir_ / "good.map"), std::logic_error);
}

}  // namespace
}  // namespace slam::loop
