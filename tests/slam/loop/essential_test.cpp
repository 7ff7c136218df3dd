// Verification without depth: synthetic correspondences (random 3D points seen by two cameras,
// one random ORB descriptor per point, exact or slightly noisy pixels) through
// LoopDetector::process. A known relative pose is recovered by the essential matrix, its length
// from the depth there is or from tracking; pure rotation, too few points, a tiny patch, no
// scale and a look-alike place's tracked pose are refused; corrupt keyframes never crash. The
// same for the PnP path (depth everywhere), an empty database and bad options.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

#include "slam/loop/loop_detector.hpp"

namespace slam::loop {
namespace {

std::shared_ptr<const Vocabulary> shipped_vocabulary() {
  static const auto v = std::make_shared<const Vocabulary>(Vocabulary::load(default_vocabulary_path()));
  return v;
}

api::CameraIntrinsics test_camera() {
  api::CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = k.fy = 460.0;
  k.cx = 320.0;
  k.cy = 240.0;
  return k;
}

// One consistent keyframe is enough here (the geometry is under test, not the islands).
LoopDetectorOptions test_options() {
  LoopDetectorOptions o;
  o.consistency = 1;
  return o;
}

Eigen::Isometry3d pose(const Eigen::Vector3d& t, double yaw_about_camera_y, double pitch = 0.0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw_about_camera_y, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = t;
  return T;
}

struct Scene {
  std::vector<Eigen::Vector3d> points_world;
  std::vector<map::Descriptor> descriptors;
};

// `n` points in front of the match camera (at the world origin, looking along +z): x, y spread
// over the view, depth in [2, 6] m; `patch_px` > 0 puts them all behind a square of that size
// around the image centre instead.
Scene make_scene(int n, std::uint32_t seed, double patch_px = 0.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), depth(2.0, 6.0);
  std::uniform_int_distribution<int> byte(0, 255);
  const api::CameraIntrinsics k = test_camera();
  Scene s;
  for (int i = 0; i < n; ++i) {
    const double z = depth(rng);
    const double u = patch_px > 0 ? k.cx + 0.5 * patch_px * unit(rng) : k.cx + 0.45 * k.width * unit(rng);
    const double v = patch_px > 0 ? k.cy + 0.5 * patch_px * unit(rng) : k.cy + 0.45 * k.height * unit(rng);
    s.points_world.emplace_back((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
    map::Descriptor d;
    for (auto& b : d) b = static_cast<std::uint8_t>(byte(rng));
    s.descriptors.push_back(d);
  }
  return s;
}

// The keyframe a camera at T_world_camera sees: the points in its image, pixel noise `noise_px`,
// depth for the first `with_depth` of them.
std::shared_ptr<map::FrameFeatures> observe(const Scene& s, const Eigen::Isometry3d& T_world_camera, double noise_px,
                                            int with_depth, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px > 0 ? noise_px : 1.0);
  const api::CameraIntrinsics k = test_camera();
  auto f = std::make_shared<map::FrameFeatures>();
  int depth_given = 0;
  for (std::size_t i = 0; i < s.points_world.size(); ++i) {
    const Eigen::Vector3d X = T_world_camera.inverse() * s.points_world[i];
    if (X.z() < 0.3) continue;
    double u = k.fx * X.x() / X.z() + k.cx, v = k.fy * X.y() / X.z() + k.cy;
    if (noise_px > 0) {
      u += noise(rng);
      v += noise(rng);
    }
    if (u < 0 || v < 0 || u >= k.width || v >= k.height) continue;
    map::KeyPointObs obs;
    obs.uv_px = Eigen::Vector2d(u, v);
    if (depth_given < with_depth) {
      obs.depth_m = X.z();
      ++depth_given;
    }
    f->points.push_back(obs);
    f->point_descriptors.push_back(s.descriptors[i]);
  }
  return f;
}

LoopKeyFrame keyframe(map::Id id, double t_s, const Eigen::Isometry3d& T_world_camera,
                      std::shared_ptr<const map::FrameFeatures> features) {
  LoopKeyFrame kf;
  kf.id = id;
  kf.t = api::Time::from_ns(static_cast<std::int64_t>(t_s * 1e9));
  kf.T_world_camera = T_world_camera;
  kf.features = std::move(features);
  return kf;
}

struct Outcome {
  std::optional<LoopCandidate> loop;
  LoopRejection why = LoopRejection::kNone;
};

// The match keyframe (id 0, t 0) then the query (id 100, t 100 s) with the given tracked poses.
Outcome run(const std::shared_ptr<const map::FrameFeatures>& match, const std::shared_ptr<const map::FrameFeatures>& query,
            const Eigen::Isometry3d& T_world_match_tracked, const Eigen::Isometry3d& T_world_query_tracked,
            const LoopDetectorOptions& options = test_options()) {
  LoopDetector detector(shipped_vocabulary(), test_camera(), options);
  EXPECT_FALSE(detector.process(keyframe(0, 0.0, T_world_match_tracked, match)));
  Outcome out;
  out.loop = detector.process(keyframe(100, 100.0, T_world_query_tracked, query));
  out.why = detector.last_rejection();
  return out;
}

double rotation_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
}

const Eigen::Isometry3d kMatch = Eigen::Isometry3d::Identity();
const Eigen::Isometry3d kQuery = pose({0.45, 0.05, 0.25}, 0.12, 0.03);

TEST(EssentialVerification, RecoversAKnownPoseWithTheTrackedScale) {
  const Scene s = make_scene(300, 1);
  const auto m = observe(s, kMatch, 0.3, 0, 2);
  const auto q = observe(s, kQuery, 0.3, 0, 3);
  ASSERT_GT(q->points.size(), 150u);
  // Tracking off by 5 cm and 0.02 rad (a small drift): the loop measures the truth, except the
  // length of the translation, which comes from tracking.
  const Eigen::Isometry3d tracked = Eigen::Translation3d(0.05, 0.0, -0.02) * kQuery *
                                    Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitY());
  const Outcome o = run(m, q, kMatch, tracked);
  ASSERT_TRUE(o.loop) << "rejection " << static_cast<int>(o.why);
  EXPECT_EQ(o.loop->geometry, LoopGeometry::kEssentialTrackedScale);
  EXPECT_GE(o.loop->inliers, 150);
  EXPECT_GT(o.loop->parallax_rad, 0.02);
  // 0.3 px noise, no refinement beyond the 5-point RANSAC: within 0.3 deg (measured 0.19 deg).
  EXPECT_LT(rotation_error(o.loop->T_match_query, kQuery), 0.005);
  EXPECT_NEAR(o.loop->T_match_query.translation().norm(), tracked.translation().norm(), 1e-9);
  const Eigen::Vector3d dir = o.loop->T_match_query.translation().normalized();
  EXPECT_LT(std::acos(std::min(1.0, dir.dot(kQuery.translation().normalized()))), 0.02);
}

TEST(EssentialVerification, TakesTheScaleFromTheDepthThereIs) {
  const Scene s = make_scene(300, 4);
  // 20 points with depth in the match keyframe: too few for PnP (30), enough for the scale.
  const auto m = observe(s, kMatch, 0.3, 20, 5);
  const auto q = observe(s, kQuery, 0.3, 0, 6);
  // Tracking's baseline 20% too long: the depth scale wins.
  Eigen::Isometry3d tracked = kQuery;
  tracked.translation() *= 1.2;
  const Outcome o = run(m, q, kMatch, tracked);
  ASSERT_TRUE(o.loop) << "rejection " << static_cast<int>(o.why);
  EXPECT_EQ(o.loop->geometry, LoopGeometry::kEssentialDepthScale);
  EXPECT_LT((o.loop->T_match_query.translation() - kQuery.translation()).norm(), 0.02);
  EXPECT_LT(rotation_error(o.loop->T_match_query, kQuery), 0.005);

  // With enough depth it is PnP, and exact.
  const auto m_depth = observe(s, kMatch, 0.0, 1000, 5);
  const auto q_exact = observe(s, kQuery, 0.0, 0, 6);
  const Outcome p = run(m_depth, q_exact, kMatch, kQuery);
  ASSERT_TRUE(p.loop);
  EXPECT_EQ(p.loop->geometry, LoopGeometry::kPnP);
  EXPECT_LT((p.loop->T_match_query.translation() - kQuery.translation()).norm(), 1e-3);
}

TEST(EssentialVerification, RelocalizesOnlyWithADepthScale) {
  const Scene s = make_scene(300, 7);
  const auto q = observe(s, kQuery, 0.3, 0, 8);
  for (int depth_points : {0, 20}) {
    LoopDetector detector(shipped_vocabulary(), test_camera(), test_options());
    detector.process(keyframe(0, 0.0, kMatch, observe(s, kMatch, 0.3, depth_points, 9)));
    LoopDetectorOptions o;
    const auto found = detector.relocalize(keyframe(1, 1.0, Eigen::Isometry3d::Identity(), q));
    if (depth_points == 0) {
      EXPECT_FALSE(found) << "no tracked pose and no depth: no scale";
    } else {
      // relocalize() asks for 50 inliers; the synthetic scene has ~250.
      ASSERT_TRUE(found);
      EXPECT_EQ(found->geometry, LoopGeometry::kEssentialDepthScale);
      EXPECT_LT((found->T_match_query.translation() - kQuery.translation()).norm(), 0.02);
    }
  }
}

TEST(EssentialVerification, RefusesPureRotation) {
  const Scene s = make_scene(300, 10);
  for (double yaw : {0.0, 0.15}) {
    const Eigen::Isometry3d rotated = pose(Eigen::Vector3d::Zero(), yaw, 0.02);
    const Outcome o = run(observe(s, kMatch, 0.3, 0, 11), observe(s, rotated, 0.3, 0, 12), kMatch,
                          Eigen::Translation3d(0.2, 0.0, 0.0) * rotated);
    EXPECT_FALSE(o.loop) << "yaw " << yaw;
    EXPECT_EQ(o.why, LoopRejection::kGeometry) << "yaw " << yaw;
  }
  // Baselines too short for the depth (1 and 3 cm at 2-6 m: median parallax ~0.002 and
  // ~0.007 rad, under 0.02), with noise and without: too little parallax.
  for (double baseline : {0.01, 0.03}) {
    for (double noise : {0.0, 0.3}) {
      const Eigen::Isometry3d nudged = pose({baseline, 0.0, 0.0}, 0.1);
      const Outcome o = run(observe(s, kMatch, noise, 0, 13), observe(s, nudged, noise, 0, 14), kMatch, nudged);
      EXPECT_FALSE(o.loop) << baseline << " m, " << noise << " px";
      EXPECT_EQ(o.why, LoopRejection::kGeometry) << baseline << " m, " << noise << " px";
    }
  }
}

TEST(EssentialVerification, RefusesTooFewPointsAndATinyPatch) {
  const Scene few = make_scene(20, 15);
  Outcome o = run(observe(few, kMatch, 0.0, 0, 16), observe(few, kQuery, 0.0, 0, 17), kMatch, kQuery);
  EXPECT_FALSE(o.loop);
  EXPECT_EQ(o.why, LoopRejection::kTooFewMatches);

  const Scene patch = make_scene(300, 18, 40.0);  // all within 40 x 40 px of the centre
  o = run(observe(patch, kMatch, 0.3, 0, 19), observe(patch, kQuery, 0.3, 0, 20), kMatch, kQuery);
  EXPECT_FALSE(o.loop);
  EXPECT_EQ(o.why, LoopRejection::kGeometry);
}

TEST(EssentialVerification, RefusesAPlanarScene) {
  // Every point on one plane (a floor seen by the tilted camera, here z = 3 + 0.3 y in the match
  // camera): the essential matrix is ambiguous, one homography explains the matches. With the
  // check off (max_planar_fraction above 1) the same pair verifies, so the check is what refuses.
  Scene s = make_scene(300, 40);
  for (auto& X : s.points_world) {
    const double ray_x = X.x() / X.z(), ray_y = X.y() / X.z();
    const double z = 3.0 / (1.0 - 0.3 * ray_y);  // the ray through the pixel meets the plane
    X = Eigen::Vector3d(ray_x * z, ray_y * z, z);
  }
  const auto m = observe(s, kMatch, 0.3, 0, 41);
  const auto q = observe(s, kQuery, 0.3, 0, 42);
  Outcome o = run(m, q, kMatch, kQuery);
  EXPECT_FALSE(o.loop);
  EXPECT_EQ(o.why, LoopRejection::kGeometry);
  LoopDetectorOptions off = test_options();
  off.max_planar_fraction = 2.0;
  o = run(m, q, kMatch, kQuery, off);
  EXPECT_TRUE(o.loop) << "rejection " << static_cast<int>(o.why);
}

TEST(EssentialVerification, RefusesALookAlikePlaceByItsTrackedPose) {
  // The same picture where tracking puts the query 3.6 m further on (an identical room next
  // door): the essential matrix verifies it, the drift check refuses it, with either scale.
  const Scene s = make_scene(300, 21);
  const Eigen::Isometry3d elsewhere = Eigen::Translation3d(3.6, 0.0, 0.0) * kQuery;
  for (int depth_points : {0, 20}) {
    const Outcome o =
        run(observe(s, kMatch, 0.3, depth_points, 22), observe(s, kQuery, 0.3, 0, 23), kMatch, elsewhere);
    EXPECT_FALSE(o.loop) << depth_points;
    // Tracking's 3.6 m baseline is too long to scale by (kGeometry); the depth-scaled loop is
    // verified and refused by the drift check.
    EXPECT_EQ(o.why, depth_points == 0 ? LoopRejection::kGeometry : LoopRejection::kImplausible) << depth_points;
  }
  // The look-alike along the direction of travel: tracking puts the query 3.6 m further along
  // the baseline's own direction, the direction the essential matrix measures. Taking
  // tracking's length, the measured pose is tracking's and the drift check passes this wrong
  // loop; the baseline cap (1 m) refuses it.
  Eigen::Isometry3d further = kQuery;
  further.translation() += 3.6 * kQuery.translation().normalized();
  const auto m = observe(s, kMatch, 0.3, 0, 24);
  const auto q = observe(s, kQuery, 0.3, 0, 25);
  const Outcome capped = run(m, q, kMatch, further);
  EXPECT_FALSE(capped.loop);
  EXPECT_EQ(capped.why, LoopRejection::kGeometry);
  LoopDetectorOptions uncapped = test_options();
  uncapped.max_tracked_baseline_m = 100.0;
  EXPECT_TRUE(run(m, q, kMatch, further, uncapped).loop) << "without the cap it passes (else this proves nothing)";
  // Without the essential fallback the depthless keyframes never verify.
  LoopDetectorOptions off = test_options();
  off.essential_fallback = false;
  const Outcome o = run(observe(s, kMatch, 0.3, 0, 22), observe(s, kQuery, 0.3, 0, 23), kMatch, kQuery, off);
  EXPECT_FALSE(o.loop);
  EXPECT_EQ(o.why, LoopRejection::kTooFewMatches);
}

TEST(EssentialVerification, NoScaleNoLoop) {
  // Inconsistent depth (the scale ratios disagree) is refused rather than averaged.
  const Scene s = make_scene(300, 24);
  auto m = observe(s, kMatch, 0.3, 20, 25);
  for (std::size_t i = 0; i < m->points.size(); ++i) {
    if (m->points[i].depth_m > 0) m->points[i].depth_m *= 0.4 + 0.15 * static_cast<double>(i);  // 0.4 ... 3.25
  }
  const Outcome o = run(m, observe(s, kQuery, 0.3, 0, 26), kMatch, kQuery);
  EXPECT_FALSE(o.loop);
  EXPECT_EQ(o.why, LoopRejection::kGeometry);
  // Tracking saying the keyframes are at the same spot gives no baseline to scale by.
  const Outcome z = run(observe(s, kMatch, 0.3, 0, 25), observe(s, kQuery, 0.3, 0, 26), kMatch,
                        Eigen::Isometry3d(kQuery.linear()));
  EXPECT_FALSE(z.loop);
}

TEST(EssentialVerification, CorruptKeyframesNeverCrash) {
  const Scene s = make_scene(300, 27);
  const auto good_m = observe(s, kMatch, 0.3, 0, 28);
  const auto good_q = observe(s, kQuery, 0.3, 0, 29);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  // Not-a-number pixels and depths, points and descriptors of different lengths, an empty frame.
  auto nan_q = std::make_shared<map::FrameFeatures>(*good_q);
  for (std::size_t i = 0; i < nan_q->points.size(); i += 2) nan_q->points[i].uv_px.x() = nan;
  auto nan_depth_m = std::make_shared<map::FrameFeatures>(*good_m);
  for (auto& p : nan_depth_m->points) p.depth_m = nan;
  auto short_points = std::make_shared<map::FrameFeatures>(*good_q);
  short_points->points.resize(short_points->points.size() / 3);
  auto short_descriptors = std::make_shared<map::FrameFeatures>(*good_m);
  short_descriptors->point_descriptors.resize(10);
  auto empty = std::make_shared<map::FrameFeatures>();
  auto same_pixel = std::make_shared<map::FrameFeatures>(*good_q);
  for (auto& p : same_pixel->points) p.uv_px = Eigen::Vector2d(100, 100);

  EXPECT_NO_THROW(run(good_m, nan_q, kMatch, kQuery));  // half the points left: may verify
  EXPECT_NO_THROW(run(nan_depth_m, good_q, kMatch, kQuery));
  for (const auto& [m, q] : std::vector<std::pair<std::shared_ptr<map::FrameFeatures>, std::shared_ptr<map::FrameFeatures>>>{
           {good_m, short_points}, {short_descriptors, good_q}, {good_m, empty}, {empty, good_q}, {good_m, same_pixel}}) {
    Outcome o;
    EXPECT_NO_THROW(o = run(m, q, kMatch, kQuery));
    if (o.loop) {  // whatever verifies must be the truth
      EXPECT_LT(rotation_error(o.loop->T_match_query, kQuery), 0.01);
    }
  }
  // A tracked pose that is not finite: no loop, no crash.
  Eigen::Isometry3d broken = kQuery;
  broken.translation().x() = nan;
  Outcome o;
  EXPECT_NO_THROW(o = run(good_m, good_q, kMatch, broken));
  EXPECT_FALSE(o.loop);
}

TEST(VerificationInput, PnPRefusesATinyPatchAndSurvivesCorruptKeyframes) {
  // Depth on every point: PnP. All points behind a 40 px patch: degenerate, refused.
  const Scene patch = make_scene(300, 30, 40.0);
  Outcome o = run(observe(patch, kMatch, 0.0, 1000, 31), observe(patch, kQuery, 0.0, 0, 32), kMatch, kQuery);
  EXPECT_FALSE(o.loop);
  EXPECT_EQ(o.why, LoopRejection::kGeometry);

  const Scene s = make_scene(300, 33);
  const auto m = observe(s, kMatch, 0.0, 1000, 34);
  const auto q = observe(s, kQuery, 0.0, 0, 35);
  ASSERT_TRUE(run(m, q, kMatch, kQuery).loop);  // the uncorrupted pair verifies
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  auto bad_depth = std::make_shared<map::FrameFeatures>(*m);  // NaN, infinite, negative depths
  for (std::size_t i = 0; i < bad_depth->points.size(); ++i) {
    bad_depth->points[i].depth_m = i % 3 == 0 ? nan : (i % 3 == 1 ? inf : -1.0);
  }
  auto bad_uv = std::make_shared<map::FrameFeatures>(*m);
  for (std::size_t i = 0; i < bad_uv->points.size(); i += 2) bad_uv->points[i].uv_px.y() = inf;
  auto short_q = std::make_shared<map::FrameFeatures>(*q);
  short_q->point_descriptors.resize(short_q->point_descriptors.size() / 2);
  auto huge_q = std::make_shared<map::FrameFeatures>(*q);
  for (auto& p : huge_q->points) p.uv_px *= 1e12;
  for (const auto& [mm, qq] : std::vector<std::pair<std::shared_ptr<map::FrameFeatures>, std::shared_ptr<map::FrameFeatures>>>{
           {bad_depth, std::make_shared<map::FrameFeatures>(*q)}, {bad_uv, std::make_shared<map::FrameFeatures>(*q)},
           {std::make_shared<map::FrameFeatures>(*m), short_q}, {std::make_shared<map::FrameFeatures>(*m), huge_q}}) {
    EXPECT_NO_THROW(o = run(mm, qq, kMatch, kQuery));
    if (o.loop) {  // what verifies must be the truth
      EXPECT_LT((o.loop->T_match_query.translation() - kQuery.translation()).norm(), 0.02);
      EXPECT_LT(rotation_error(o.loop->T_match_query, kQuery), 0.01);
    }
  }
}

TEST(VerificationInput, EmptyDatabaseAndNullFeaturesFindNothing) {
  const Scene s = make_scene(300, 36);
  LoopDetector detector(shipped_vocabulary(), test_camera(), test_options());
  const auto q = observe(s, kQuery, 0.0, 1000, 37);
  EXPECT_FALSE(detector.relocalize(keyframe(0, 0.0, kQuery, q)));  // nothing in the database
  EXPECT_FALSE(detector.process(keyframe(0, 0.0, kQuery, q)));
  EXPECT_EQ(detector.last_rejection(), LoopRejection::kNoCandidate);
  EXPECT_FALSE(detector.process(keyframe(100, 100.0, kQuery, nullptr)));  // no features
  EXPECT_FALSE(detector.relocalize(keyframe(101, 101.0, kQuery, nullptr)));
  EXPECT_FALSE(detector.relocalize(keyframe(102, 102.0, kQuery, std::make_shared<map::FrameFeatures>())));
}

TEST(VerificationInput, RejectsBadVerificationOptions) {
  const auto bad = [](auto change) {
    LoopDetectorOptions o;
    change(o);
    return o;
  };
  for (const LoopDetectorOptions& o :
       {bad([](LoopDetectorOptions& x) { x.essential_threshold_px = 0; }),
        bad([](LoopDetectorOptions& x) { x.min_parallax_rad = -0.1; }),
        bad([](LoopDetectorOptions& x) { x.min_scale_points = 0; }),
        bad([](LoopDetectorOptions& x) { x.max_scale_spread = std::numeric_limits<double>::quiet_NaN(); }),
        bad([](LoopDetectorOptions& x) { x.min_tracked_baseline_m = -1; }),
        bad([](LoopDetectorOptions& x) { x.min_inliers = 3; }),
        bad([](LoopDetectorOptions& x) { x.max_planar_fraction = 0; }),
        bad([](LoopDetectorOptions& x) { x.max_tracked_baseline_m = 0.01; })}) {
    EXPECT_THROW(LoopDetector(shipped_vocabulary(), test_camera(), o), std::invalid_argument);
  }
}

}  // namespace
}  // namespace slam::loop
