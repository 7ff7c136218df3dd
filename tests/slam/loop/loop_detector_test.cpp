// Loop detection on simulator keyframes: a second pass over the same place, later in time,
// closes a loop whose PnP pose agrees with the ground truth; the first pass (only near in time)
// and a pass through another world close none; relocalization; the loops correcting a drifted
// pass through the 4-DoF graph; bad input is rejected.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/recorder.hpp"
#include "slam/loop/loop_detector.hpp"
#include "slam/loop/pose_graph.hpp"
#include "slam/loop/testing/dataset_keyframes.hpp"

namespace slam::loop {
namespace {

namespace fs = std::filesystem;

struct Pass {
  std::vector<LoopKeyFrame> keyframes;
  api::CameraIntrinsics camera;
};

// Every `stride`-th frame from `offset` of a 4 s recording as a keyframe (ORB, depth, true
// pose), ids from `first_id` and stamps shifted by `dt_s`.
Pass read_pass(const std::string& scenario, int offset, int stride, map::Id first_id, double dt_s) {
  const fs::path dir = sim::record_once(scenario, 4.0, fs::temp_directory_path() / ("robotd_loop_test_" + scenario));
  Pass pass;
  testing::DatasetKeyFrameOptions o;
  o.offset = offset;
  o.stride = stride;
  pass.camera = testing::for_each_dataset_keyframe(dir, o, [&](const testing::DatasetKeyFrame& k) {
    LoopKeyFrame kf = k.keyframe;
    kf.id += first_id;
    kf.t = api::Time::from_ns(kf.t.ns() + static_cast<std::int64_t>(dt_s * 1e9));
    pass.keyframes.push_back(std::move(kf));
  });
  return pass;
}

std::shared_ptr<const Vocabulary> shipped_vocabulary() {
  static const auto v = std::make_shared<const Vocabulary>(Vocabulary::load(default_vocabulary_path()));
  return v;
}

// A first pass over the start of in_ge_quad, a second pass over the same frames shifted by 3
// (0.1 s) and 100 s later, and a pass through another world, read once for the tests below.
class LoopDetectorOnSim : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    first_ = new Pass(read_pass("in_ge_quad", 0, 6, 0, 0.0));
    second_ = new Pass(read_pass("in_ge_quad", 3, 6, 100, 100.0));
    elsewhere_ = new Pass(read_pass("od_cuboid", 0, 6, 200, 200.0));
  }
  static void TearDownTestSuite() {
    delete first_;
    delete second_;
    delete elsewhere_;
  }
  static Pass* first_;
  static Pass* second_;
  static Pass* elsewhere_;
};
Pass* LoopDetectorOnSim::first_ = nullptr;
Pass* LoopDetectorOnSim::second_ = nullptr;
Pass* LoopDetectorOnSim::elsewhere_ = nullptr;

TEST_F(LoopDetectorOnSim, SecondPassClosesALoopWithTheTruePose) {
  const Pass& first = *first_;
  const Pass& second = *second_;
  const Pass& elsewhere = *elsewhere_;
  ASSERT_GE(first.keyframes.size(), 15u);

  LoopDetector detector(shipped_vocabulary(), first.camera);
  for (const auto& kf : first.keyframes) {
    EXPECT_FALSE(detector.process(kf)) << "keyframe " << kf.id << " is only near in time";
    EXPECT_EQ(detector.last_rejection(), LoopRejection::kNoCandidate);
  }
  int loops = 0;
  for (const auto& kf : second.keyframes) {
    const auto loop = detector.process(kf);
    if (!loop) continue;
    ++loops;
    EXPECT_EQ(loop->query_id, kf.id);
    ASSERT_LT(loop->match_id, 100) << "matched " << loop->match_id;
    EXPECT_GE(loop->inliers, 30);
    const Eigen::Isometry3d truth =
        first.keyframes[static_cast<std::size_t>(loop->match_id)].T_world_camera.inverse() * kf.T_world_camera;
    const Eigen::Isometry3d error = truth.inverse() * loop->T_match_query;
    EXPECT_LT(error.translation().norm(), 0.01) << "loop " << kf.id << " -> " << loop->match_id;
    EXPECT_LT(Eigen::AngleAxisd(error.linear()).angle(), 0.01) << "loop " << kf.id << " -> " << loop->match_id;
  }
  // Measured: 6-7 loops over 20 keyframes, PnP within 1 mm of the truth (the simulator is
  // exact). The first comes at the pass's second keyframe (geometric consistency with its
  // predecessor), then one per 3 keyframes at most (temporal consistency).
  EXPECT_GE(loops, 3);
  EXPECT_LE(loops, static_cast<int>(second.keyframes.size()) / 3 + 1);
  for (const auto& kf : elsewhere.keyframes) {
    const auto loop = detector.process(kf);
    EXPECT_FALSE(loop) << "keyframe " << kf.id << " of another world matched " << (loop ? loop->match_id : -1);
  }

  // The same second pass where tracking puts the camera 1.2 m away (as a place that only looks
  // the same, the simulated rooms repeat their textures): verified by PnP, refused as a
  // correction beyond plausible drift.
  LoopDetector aliased(shipped_vocabulary(), first.camera);
  for (const auto& kf : first.keyframes) aliased.process(kf);
  int implausible = 0;
  for (LoopKeyFrame kf : second.keyframes) {
    kf.T_world_camera.translation() += Eigen::Vector3d(1.2, 0.0, 0.0);
    EXPECT_FALSE(aliased.process(kf)) << "keyframe " << kf.id;
    implausible += aliased.last_rejection() == LoopRejection::kImplausible;
  }
  EXPECT_GE(implausible, 3);
}

// A revisit of two keyframes (a run that ends where it started): too short for temporal
// consistency (3 keyframes in a row), closed by geometric consistency, the second keyframe's
// predecessor seeing the same place with the same correction.
TEST_F(LoopDetectorOnSim, ARevisitOfTwoKeyframesClosesByNeighbourConsistency) {
  for (const int neighbour_consistency : {1, 0}) {
    LoopDetectorOptions o;
    o.neighbour_consistency = neighbour_consistency;
    LoopDetector detector(shipped_vocabulary(), first_->camera, o);
    for (const auto& kf : first_->keyframes) detector.process(kf);
    ASSERT_GE(second_->keyframes.size(), 2u);
    EXPECT_FALSE(detector.process(second_->keyframes[0]))
        << "its predecessor is near the matches in time: nothing to agree with";
    const auto loop = detector.process(second_->keyframes[1]);
    if (neighbour_consistency == 0) {
      EXPECT_FALSE(loop) << "temporal consistency alone needs 3 keyframes";
      EXPECT_EQ(detector.last_rejection(), LoopRejection::kNotConsistent);
      continue;
    }
    ASSERT_TRUE(loop);
    EXPECT_EQ(loop->query_id, second_->keyframes[1].id);
    ASSERT_LT(loop->match_id, 100);
    const Eigen::Isometry3d truth = first_->keyframes[static_cast<std::size_t>(loop->match_id)].T_world_camera.inverse() *
                                    second_->keyframes[1].T_world_camera;
    EXPECT_LT((truth.inverse() * loop->T_match_query).translation().norm(), 0.01);
    // And not again right after: the next loops need temporal consistency.
    EXPECT_FALSE(detector.process(second_->keyframes[2]));
  }

  // The predecessor must ask for the same correction: with tracking's pose of the second
  // keyframe 0.25 m off (within the drift bound, so the loop itself verifies) and its
  // predecessor's not, they disagree by 0.25 m and the loop is refused.
  LoopDetector detector(shipped_vocabulary(), first_->camera);
  for (const auto& kf : first_->keyframes) detector.process(kf);
  detector.process(second_->keyframes[0]);
  LoopKeyFrame shifted = second_->keyframes[1];
  shifted.T_world_camera.translation() += Eigen::Vector3d(0.0, 0.25, 0.0);
  EXPECT_FALSE(detector.process(shifted));
  EXPECT_EQ(detector.last_rejection(), LoopRejection::kNotConsistent) << "verified, but its predecessor disagrees";
}

TEST_F(LoopDetectorOnSim, RelocalizesInTheMapOfTheFirstPass) {
  // These frames see the tiled floor alone, which the off-plane rule refuses for relocalization
  // (LoopCloserRelocalization.AViewOfOnePlaneOnlyNeedsAPrior); here the PnP itself is under test.
  LoopDetectorOptions o;
  o.relocalization_min_off_plane_inliers = 0;
  LoopDetector detector(shipped_vocabulary(), first_->camera, o);
  for (const auto& kf : first_->keyframes) detector.process(kf);
  const std::size_t size = detector.database().size();
  int found = 0;
  for (const auto& kf : second_->keyframes) {
    LoopKeyFrame lost = kf;
    lost.T_world_camera = Eigen::Isometry3d::Identity();  // tracking knows nothing
    const auto loop = detector.relocalize(lost);
    if (!loop) continue;
    ++found;
    const Eigen::Isometry3d T_world_camera =
        first_->keyframes[static_cast<std::size_t>(loop->match_id)].T_world_camera * loop->T_match_query;
    EXPECT_LT((T_world_camera.translation() - kf.T_world_camera.translation()).norm(), 0.01) << "frame " << kf.id;
  }
  EXPECT_GE(found, static_cast<int>(second_->keyframes.size()) * 3 / 4);  // measured: 20 of 20
  EXPECT_EQ(detector.database().size(), size);  // relocalize() adds nothing
  for (const auto& kf : elsewhere_->keyframes) {
    EXPECT_FALSE(detector.relocalize(kf)) << "keyframe " << kf.id << " of another world";
  }
}

// Detection and the 4-DoF graph together: the second pass arrives with a drift (about 0.23 m
// and 0.03 rad of heading, as after a lap of odometry, within the detector's plausibility bound
// of 0.3 m + 1% of the path); its loops to the first pass pull it back onto the truth. The
// passes are linked only through the loops (no odometry edge between them).
TEST_F(LoopDetectorOnSim, LoopEdgesPullADriftedPassBackOntoTheTruth) {
  const Eigen::Isometry3d drift =
      Eigen::Translation3d(0.15, -0.05, 0.0) * Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitZ());
  LoopDetector detector(shipped_vocabulary(), first_->camera);
  std::vector<Eigen::Isometry3d> poses, truth;
  std::vector<PoseGraphEdge> loops;
  const std::size_t n_first = first_->keyframes.size();
  for (const auto& kf : first_->keyframes) {
    detector.process(kf);
    poses.push_back(kf.T_world_camera);
    truth.push_back(kf.T_world_camera);
  }
  for (LoopKeyFrame kf : second_->keyframes) {
    truth.push_back(kf.T_world_camera);
    kf.T_world_camera = drift * kf.T_world_camera;
    poses.push_back(kf.T_world_camera);
    if (const auto loop = detector.process(kf)) {
      loops.push_back({static_cast<std::size_t>(loop->match_id), poses.size() - 1, loop->T_match_query, EdgeKind::kLoop});
    }
  }
  ASSERT_GE(loops.size(), 3u);
  const std::vector<Eigen::Isometry3d> first(poses.begin(), poses.begin() + static_cast<std::ptrdiff_t>(n_first));
  const std::vector<Eigen::Isometry3d> second(poses.begin() + static_cast<std::ptrdiff_t>(n_first), poses.end());
  std::vector<PoseGraphEdge> edges = sequential_edges(first, 4);
  for (PoseGraphEdge e : sequential_edges(second, 4)) {
    e.from += n_first;
    e.to += n_first;
    edges.push_back(e);
  }
  edges.insert(edges.end(), loops.begin(), loops.end());
  const PoseGraphResult r = optimize_pose_graph(poses, edges);
  double before = 0.0, after = 0.0;
  for (std::size_t k = n_first; k < poses.size(); ++k) {
    before = std::max(before, (poses[k].translation() - truth[k].translation()).norm());
    after = std::max(after, (r.T_world_body[k].translation() - truth[k].translation()).norm());
  }
  EXPECT_GT(before, 0.2);
  EXPECT_LT(after, 0.02) << "before " << before << " m";
  for (std::size_t k = 0; k < n_first; ++k) {
    EXPECT_LT((r.T_world_body[k].translation() - truth[k].translation()).norm(), 0.005) << k;  // the map stays
  }
}

// Two identical rooms (in_alias: rooms 3.6 m apart, the same faces and textures): the first
// 5 s of the recording drive through room 0, from 10 s on the robot is at the same poses in
// room 1. Placed 100 s and 100 ids later, with the true poses as "tracking", the room-1 keyframes
// find room 0 in the database and PnP verifies the look-alike (the pictures are the same); the
// drift check refuses every one: no loop between the two rooms. Without the check they are
// accepted, 3.6 m from the truth. Relocalization, which has no tracked pose, anchors them in
// room 0 unless given a prior.
TEST(LoopDetector, AcceptsNoLoopBetweenTwoIdenticalRooms) {
  const fs::path dir = sim::record_once("in_alias", 14.0, fs::temp_directory_path() / "robotd_loop_test_in_alias");
  std::vector<LoopKeyFrame> room0, room1;
  testing::DatasetKeyFrameOptions o;
  o.stride = 6;
  std::optional<api::Time> t0;
  const api::CameraIntrinsics camera = testing::for_each_dataset_keyframe(dir, o, [&](const testing::DatasetKeyFrame& k) {
    if (!t0) t0 = k.keyframe.t;
    const double t = api::seconds_between(k.keyframe.t, *t0);
    LoopKeyFrame kf = k.keyframe;
    if (t < 5.0) {
      ASSERT_LT(kf.T_world_camera.translation().x(), 3.6) << "room 0";
      room0.push_back(kf);
    } else if (t >= 10.0) {
      ASSERT_GT(kf.T_world_camera.translation().x(), 3.6) << "room 1";
      ASSERT_LT(kf.T_world_camera.translation().x(), 7.2) << "room 1";
      kf.id += 100;
      kf.t = api::Time::from_ns(kf.t.ns() + 100'000'000'000);
      room1.push_back(kf);
    }
  });
  ASSERT_GE(room0.size(), 20u);
  ASSERT_GE(room1.size(), 15u);
  for (bool plausibility : {true, false}) {
    LoopDetectorOptions options;
    if (!plausibility) options.max_correction_floor_m = options.max_rotation_correction_rad = 1e9;
    LoopDetector detector(shipped_vocabulary(), camera, options);
    for (const auto& kf : room0) detector.process(kf);
    int implausible = 0, false_loops = 0;
    for (const auto& kf : room1) {
      const auto loop = detector.process(kf);
      implausible += detector.last_rejection() == LoopRejection::kImplausible;
      if (!loop) continue;
      const Eigen::Isometry3d truth = room0[static_cast<std::size_t>(loop->match_id)].T_world_camera.inverse() * kf.T_world_camera;
      const double error_m = (truth.inverse() * loop->T_match_query).translation().norm();
      false_loops += error_m > 0.3;
      EXPECT_FALSE(plausibility) << "keyframe " << kf.id << " -> " << loop->match_id << ", " << error_m << " m off the truth";
    }
    if (plausibility) {
      EXPECT_GE(implausible, 3) << "the look-alike room should verify geometrically (else this test proves nothing)";
    } else {
      EXPECT_GE(false_loops, 1) << "without the drift check the look-alike room is accepted";
    }
  }
  // Relocalization has no drift check: without a prior a room-1 frame anchors in room 0's map
  // (wrongly, there is no room 1 in it); with a prior near its true pose it is refused. (The
  // off-plane rule is off here: these frames see mostly floor, which it would refuse anyway;
  // the prior is under test.)
  LoopDetectorOptions no_plane_rule;
  no_plane_rule.relocalization_min_off_plane_inliers = 0;
  LoopDetector detector(shipped_vocabulary(), camera, no_plane_rule);
  for (const auto& kf : room0) detector.process(kf);
  int anchored = 0;
  for (const auto& kf : room1) {
    if (const auto r = detector.relocalize(kf)) {
      ++anchored;
      const Eigen::Vector3d at = (room0[static_cast<std::size_t>(r->match_id)].T_world_camera * r->T_match_query).translation();
      EXPECT_LT(at.x(), 3.6) << "anchored in room 0";
    }
    LoopDetector::RelocalizationPrior prior;
    prior.T_world_camera = Eigen::Translation3d(0.1, -0.05, 0.0) * kf.T_world_camera;
    EXPECT_FALSE(detector.relocalize(kf, prior)) << "keyframe " << kf.id;
  }
  EXPECT_GE(anchored, 3) << "the look-alike should relocalize without a prior (else the prior test proves nothing)";
  // A frame of room 0 itself, with the prior near its pose, relocalizes there.
  LoopDetector::RelocalizationPrior prior;
  prior.T_world_camera = Eigen::Translation3d(0.1, -0.05, 0.0) * room0[10].T_world_camera;
  LoopKeyFrame again = room0[10];
  again.id = 1000;
  const auto r = detector.relocalize(again, prior);
  ASSERT_TRUE(r);
  EXPECT_LT((room0[static_cast<std::size_t>(r->match_id)].T_world_camera * r->T_match_query).translation().x(), 3.6);
}

TEST(LoopDetector, RejectsBadInput) {
  api::CameraIntrinsics camera;
  EXPECT_THROW(LoopDetector(nullptr, camera), std::invalid_argument);
  EXPECT_THROW(LoopDetector(std::make_shared<const Vocabulary>(), camera), std::invalid_argument);
  api::CameraIntrinsics bad = camera;
  bad.fx = 0;
  EXPECT_THROW(LoopDetector(shipped_vocabulary(), bad), std::invalid_argument);
  LoopDetector detector(shipped_vocabulary(), camera);
  LoopKeyFrame kf;
  kf.id = 5;
  EXPECT_FALSE(detector.process(kf));  // no features: nothing found, no crash
  EXPECT_THROW(detector.process(kf), std::invalid_argument);  // id not increasing
  EXPECT_FALSE(detector.relocalize(kf));
}

TEST(LoopDetector, TheDriftBoundsPathAddsStepsAndNothingForANonFinitePose) {
  Eigen::Isometry3d a = Eigen::Isometry3d::Identity(), b = Eigen::Isometry3d::Identity();
  b.translation() = Eigen::Vector3d(3.0, 4.0, 0.0);
  EXPECT_DOUBLE_EQ(path_after(1.5, a, b), 6.5);
  Eigen::Isometry3d lost = Eigen::Isometry3d::Identity();
  lost.translation().x() = std::nan("");
  // A keyframe whose tracked pose is not finite must not make every later path NaN (which would
  // refuse every later loop as implausible).
  EXPECT_DOUBLE_EQ(path_after(1.5, a, lost), 1.5);
  EXPECT_DOUBLE_EQ(path_after(1.5, lost, b), 1.5);
}

}  // namespace
}  // namespace slam::loop

namespace slam::loop {
namespace {

// Relocalization with a prior against the union of the keyframes near it (ORB-SLAM3's local-map
// search; LoopDetectorOptions::relocalization_local_keyframes): keyframes every 0.5 s (0.2 m) of
// in_ge_quad's first leg up to 4 s of driving, then views 0.08-0.48 m ahead of the last one (the
// floor ahead of the tilted camera grows in scale and fewer of one keyframe's features match).
// Prior: the truth 2.8 cm / 0.01 rad off, bounds as after ~2 m on the wheels.
class LoopDetectorLocalMap : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const fs::path dir =
        sim::record_once("in_ge_quad", 7.0, fs::temp_directory_path() / "robotd_loop_test_in_ge_quad_7s");
    frames_ = new std::vector<LoopKeyFrame>;
    testing::DatasetKeyFrameOptions o;
    o.stride = 3;
    camera_ = testing::for_each_dataset_keyframe(
        dir, o, [&](const testing::DatasetKeyFrame& k) { frames_->push_back(k.keyframe); });
  }
  static void TearDownTestSuite() { delete frames_; }

  static constexpr int kLastKeyframe = 150;  // frame index (every 15th from 0 is a keyframe)
  static const LoopKeyFrame& frame(int index) { return (*frames_)[static_cast<std::size_t>(index / 3)]; }
  static std::unique_ptr<LoopDetector> detector(std::size_t local_keyframes) {
    LoopDetectorOptions options;
    options.relocalization_local_keyframes = local_keyframes;
    auto d = std::make_unique<LoopDetector>(shipped_vocabulary(), camera_, options);
    for (int f = 0; f <= kLastKeyframe; f += 15) d->insert(frame(f));
    return d;
  }
  static LoopDetector::RelocalizationPrior prior_at(const Eigen::Isometry3d& T_world_camera) {
    LoopDetector::RelocalizationPrior prior;
    prior.T_world_camera = T_world_camera * Eigen::Translation3d(0.02, 0.0, 0.02) *
                           Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY());
    prior.max_distance_m = 0.3;
    prior.max_rotation_rad = 0.15;
    prior.search_distance_m = 0.08;
    prior.search_rotation_rad = 0.04;
    return prior;
  }
  // Where the relocalization puts the camera (the stored keyframes have true poses).
  static Eigen::Isometry3d relocalized(const LoopCandidate& c) {
    for (const auto& f : *frames_) {
      if (f.id == c.match_id) return f.T_world_camera * c.T_match_query;
    }
    ADD_FAILURE() << "no keyframe " << c.match_id;
    return Eigen::Isometry3d::Identity();
  }

  static std::vector<LoopKeyFrame>* frames_;
  static api::CameraIntrinsics camera_;
};
std::vector<LoopKeyFrame>* LoopDetectorLocalMap::frames_ = nullptr;
api::CameraIntrinsics LoopDetectorLocalMap::camera_;

TEST_F(LoopDetectorLocalMap, MoreInliersThanOneKeyframeAndTheCameraWhereItIs) {
  const auto single = detector(0), local = detector(8);
  for (int ahead = 6; ahead <= 36; ahead += 6) {
    LoopKeyFrame q = frame(kLastKeyframe + ahead);
    q.id = 10000;
    const auto prior = prior_at(q.T_world_camera);
    const auto one = single->relocalize(q, prior);
    const auto many = local->relocalize(q, prior);
    const double dist = (q.T_world_camera.translation() - frame(kLastKeyframe).T_world_camera.translation()).norm();
    std::printf("%.2f m ahead of the last keyframe: one keyframe %d inliers, the local map %d\n", dist,
                one ? one->inliers : 0, many ? many->inliers : 0);
    ASSERT_TRUE(many.has_value()) << dist << " m ahead";
    const Eigen::Isometry3d err = q.T_world_camera.inverse() * relocalized(*many);
    EXPECT_LT(err.translation().norm(), 0.01) << dist;
    EXPECT_LT(Eigen::AngleAxisd(err.linear()).angle(), 0.01) << dist;
    // The union holds the single keyframes' points: never fewer inliers, here 15% more.
    if (one) {
      EXPECT_GE(many->inliers, one->inliers * 115 / 100) << dist;
    }
  }
}

// A prior 1 m off the truth (a wheel odometry gone wrong): the window holds other floor, no
// relocalization (and none could be wrong by more than the bounds).
TEST_F(LoopDetectorLocalMap, APriorFarFromTheTruthFindsNothing) {
  const auto local = detector(8);
  for (int ahead : {6, 18, 30}) {
    LoopKeyFrame q = frame(kLastKeyframe + ahead);
    q.id = 10000;
    const Eigen::Isometry3d wrong = q.T_world_camera * Eigen::Translation3d(0.0, 0.0, -1.0);  // 1 m back
    const auto found = local->relocalize(q, prior_at(wrong));
    EXPECT_FALSE(found.has_value()) << ahead << ": " << (found ? found->inliers : 0) << " inliers";
  }
}

}  // namespace
}  // namespace slam::loop
