#include "slam/map/map.hpp"

#include <gtest/gtest.h>

#include <random>

namespace slam::map {
namespace {

// A keyframe at position x_m (camera looking along z) with n keypoints at depth 2 m, octave 0.
KeyFrame make_keyframe(double x_m, int n) {
  auto f = std::make_shared<FrameFeatures>();
  std::mt19937 rng(7);
  for (int i = 0; i < n; ++i) {
    KeyPointObs k;
    k.uv_px = Eigen::Vector2d(10.0 * i, 20.0);
    k.depth_m = 2.0;
    f->points.push_back(k);
    Descriptor d{};
    for (auto& b : d) b = static_cast<std::uint8_t>(rng());
    f->point_descriptors.push_back(d);
  }
  KeyFrame kf;
  kf.features = f;
  kf.T_world_camera.translation() = Eigen::Vector3d(x_m, 0.0, 0.0);
  return kf;
}

TEST(Descriptor, HammingAndRepresentative) {
  Descriptor a{}, b{};
  b[0] = 0xff;
  b[31] = 0x01;
  EXPECT_EQ(hamming(a, b), 9);
  Descriptor c = a;
  c[5] = 0x03;
  // a is at distance 2 from c and 9 from b: the median-closest is a.
  EXPECT_EQ(representative({b, a, c}), a);
}

TEST(MapData, ObservationsAreKeptOnBothSidesAndLandmarksDieWithTheirLastObservation) {
  MapData m;
  const Id kf0 = m.add_keyframe(make_keyframe(0.0, 5));
  const Id p = m.add_point(MapPoint{});
  m.add_point_observation(kf0, p, 3);
  EXPECT_EQ(m.keyframe(kf0)->point_ids[3], p);
  EXPECT_EQ(m.point(p)->observations.at(kf0), 3);
  EXPECT_EQ(m.point(p)->first_keyframe, kf0);
  m.erase_point_observation(kf0, p);
  EXPECT_EQ(m.point(p), nullptr);
  EXPECT_EQ(m.keyframe(kf0)->point_ids[3], kNoId);
}

TEST(MapData, CovisibilityCountsSharedPointsAndIsSymmetric) {
  MapData m;
  const Id a = m.add_keyframe(make_keyframe(0.0, 30));
  const Id b = m.add_keyframe(make_keyframe(0.1, 30));
  const Id c = m.add_keyframe(make_keyframe(0.2, 30));
  for (int i = 0; i < 20; ++i) {
    const Id p = m.add_point(MapPoint{});
    m.add_point_observation(a, p, i);
    m.add_point_observation(b, p, i);
    if (i < 16) m.add_point_observation(c, p, i);
  }
  m.update_covisibility(c);
  m.update_covisibility(b);
  m.update_covisibility(a);
  EXPECT_EQ(m.keyframe(a)->covisibility.at(b), 20);
  EXPECT_EQ(m.keyframe(b)->covisibility.at(a), 20);
  EXPECT_EQ(m.keyframe(a)->covisibility.at(c), 16);
  EXPECT_EQ(m.best_covisible(a, 5), (std::vector<Id>{b, c}));
  EXPECT_EQ(m.best_covisible(a, 1), (std::vector<Id>{b}));
}

TEST(MapData, UpdatePointSetsDescriptorNormalAndDistanceRange) {
  MapData m(PyramidInfo{1.2, 8});
  const Id a = m.add_keyframe(make_keyframe(0.0, 3));
  const Id b = m.add_keyframe(make_keyframe(2.0, 3));
  MapPoint mp;
  mp.position_world_m = Eigen::Vector3d(1.0, 0.0, 2.0);
  const Id p = m.add_point(mp);
  m.add_point_observation(a, p, 1);
  m.add_point_observation(b, p, 1);
  m.update_point(p);
  const MapPoint& q = *m.point(p);
  // Viewing directions (1, 0, 2) and (-1, 0, 2) average to +z.
  EXPECT_NEAR(q.normal_world.z(), 1.0, 1e-12);
  EXPECT_NEAR(q.max_distance_m, std::sqrt(5.0), 1e-12);  // octave 0, scale 1
  EXPECT_NEAR(q.min_distance_m, std::sqrt(5.0) / std::pow(1.2, 7), 1e-12);
  EXPECT_EQ(q.descriptor, m.keyframe(a)->features->point_descriptors[1]);
}

TEST(MapData, CullLandmarksRemovesLowFoundRatioAndUnconfirmedPoints) {
  MapData m;
  CullingOptions o;
  const Id k0 = m.add_keyframe(make_keyframe(0.0, 10));
  MapPoint good, rarely_found, lonely;
  rarely_found.visible = 10;
  rarely_found.found = 1;
  const Id g = m.add_point(good), r = m.add_point(rarely_found), l = m.add_point(lonely);
  m.add_point_observation(k0, g, 0);
  m.add_point_observation(k0, r, 1);
  m.add_point_observation(k0, l, 2);
  const Id k1 = m.add_keyframe(make_keyframe(0.1, 10));
  m.add_point_observation(k1, g, 0);
  m.add_point_observation(k1, r, 1);
  EXPECT_EQ(m.cull_landmarks(k1, o), 1);  // the found ratio 0.1 < 0.25; lonely is still in grace
  EXPECT_EQ(m.point(r), nullptr);
  EXPECT_EQ(m.keyframe(k1)->point_ids[1], kNoId);
  const Id k2 = m.add_keyframe(make_keyframe(0.2, 10));
  EXPECT_EQ(m.cull_landmarks(k2, o), 1);  // two keyframes on, lonely has one observation
  EXPECT_EQ(m.point(l), nullptr);
  EXPECT_NE(m.point(g), nullptr);
}

TEST(MapData, RedundantKeyframeIsCulledByTheNinetyPercentRule) {
  MapData m;
  CullingOptions o;
  o.redundant_min_landmarks = 10;
  std::vector<Id> kfs;
  for (int k = 0; k < 5; ++k) kfs.push_back(m.add_keyframe(make_keyframe(0.05 * k, 50)));
  m.keyframe(kfs[0])->fixed = true;
  // Every point is seen by all five keyframes: each of kfs 1..3 is redundant for 50/50 points.
  for (int i = 0; i < 50; ++i) {
    const Id p = m.add_point(MapPoint{});
    for (Id k : kfs) m.add_point_observation(k, p, i);
  }
  for (Id k : kfs) m.update_covisibility(k);
  // Ties go to the newest first: kfs[3] (4 other observers per point), then kfs[2] (3 others);
  // then kfs[1]'s points have only 2 other observers left, and kfs[0] is fixed.
  const auto erased = m.cull_keyframes(kfs[4], o);
  EXPECT_EQ(erased, (std::vector<Id>{kfs[3], kfs[2]}));
  for (Id e : erased) EXPECT_EQ(m.keyframe(e), nullptr);
  EXPECT_EQ(m.keyframes().size(), 3u);
  for (const auto& [id, p] : m.points()) EXPECT_EQ(p.observations.size(), 3u);
}

TEST(MapData, KeyframeWithFewLandmarksIsNotCulled) {
  MapData m;
  CullingOptions o;  // redundant_min_landmarks 40
  std::vector<Id> kfs;
  for (int k = 0; k < 5; ++k) kfs.push_back(m.add_keyframe(make_keyframe(0.05 * k, 20)));
  for (int i = 0; i < 20; ++i) {
    const Id p = m.add_point(MapPoint{});
    for (Id k : kfs) m.add_point_observation(k, p, i);
  }
  for (Id k : kfs) m.update_covisibility(k);
  EXPECT_TRUE(m.cull_keyframes(kfs[4], o).empty());
}

TEST(MapData, ReplacePointMergesObservations) {
  MapData m;
  const Id a = m.add_keyframe(make_keyframe(0.0, 4));
  const Id b = m.add_keyframe(make_keyframe(0.1, 4));
  const Id p = m.add_point(MapPoint{}), q = m.add_point(MapPoint{});
  m.add_point_observation(a, p, 0);
  m.add_point_observation(b, q, 2);
  m.replace_point(q, p);
  EXPECT_EQ(m.point(q), nullptr);
  EXPECT_EQ(m.point(p)->observations.size(), 2u);
  EXPECT_EQ(m.keyframe(b)->point_ids[2], p);
}

TEST(Map, WriteAndReadHoldTheLock) {
  Map map;
  const Id id = map.write([](MapData& m) { return m.add_point(MapPoint{}); });
  EXPECT_EQ(map.read([&](const MapData& m) { return m.points().count(id); }), 1u);
}

}  // namespace
}  // namespace slam::map
