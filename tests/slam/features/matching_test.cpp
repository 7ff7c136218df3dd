#include "slam/features/matching.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "test_images.hpp"

namespace slam::features {
namespace {

Descriptor with_bits(std::initializer_list<int> bits) {
  Descriptor d{};
  for (const int b : bits) d[b / 8] |= static_cast<std::uint8_t>(1u << (b % 8));
  return d;
}

Descriptor random_descriptor(std::mt19937* rng) {
  Descriptor d;
  for (auto& byte : d) byte = static_cast<std::uint8_t>((*rng)() & 0xFF);
  return d;
}

TEST(Hamming, CountsDifferingBits) {
  EXPECT_EQ(hamming_distance(Descriptor{}, Descriptor{}), 0);
  EXPECT_EQ(hamming_distance(with_bits({0, 63, 64, 255}), Descriptor{}), 4);
  Descriptor ones;
  ones.fill(0xFF);
  EXPECT_EQ(hamming_distance(ones, Descriptor{}), 256);
  EXPECT_EQ(hamming_distance(with_bits({1, 2, 3}), with_bits({2, 3, 4})), 2);
}

TEST(Hamming, BatchDistancesEqualThePairwiseOnes) {
  std::mt19937 rng(5);
  const Descriptor q = random_descriptor(&rng);
  std::vector<Descriptor> train(257);
  for (auto& d : train) d = random_descriptor(&rng);
  train[3] = q;  // distance 0
  std::vector<int> out(train.size(), -1);
  hamming_distances(q, train, out.data());
  for (std::size_t i = 0; i < train.size(); ++i) {
    ASSERT_EQ(out[i], hamming_distance(q, train[i])) << i;
  }
  EXPECT_EQ(out[3], 0);
  const std::vector<int> idx = {256, 3, 0, 3};
  std::vector<int> sub(idx.size(), -1);
  hamming_distances(q, train, idx, sub.data());
  EXPECT_EQ(sub, (std::vector<int>{out[256], 0, out[0], 0}));
  const std::vector<int> bad = {257};
  EXPECT_THROW(hamming_distances(q, train, bad, sub.data()), std::out_of_range);
}

TEST(MatchDescriptors, ThresholdRatioAndOneMatchPerTrain) {
  std::mt19937 rng(7);
  const Descriptor a = random_descriptor(&rng);
  const Descriptor b = random_descriptor(&rng);
  auto flip = [](Descriptor d, int n) {
    for (int i = 0; i < n; ++i) d[i / 8] ^= static_cast<std::uint8_t>(1u << (i % 8));
    return d;
  };
  // Train: a with 10 bits flipped, b with 70 flipped (beyond the threshold 64), a with 12.
  const std::vector<Descriptor> train = {flip(a, 10), flip(b, 70), flip(a, 12)};
  // Query 0 (a): best 10, second 12: ambiguous, the ratio test rejects it.
  MatchOptions opt;
  auto m = match_descriptors(std::vector<Descriptor>{a}, train, opt);
  EXPECT_TRUE(m.empty());
  // Without the ratio test it matches train 0 at distance 10.
  opt.ratio = 1.0f;
  m = match_descriptors(std::vector<Descriptor>{a}, train, opt);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].train_index, 0);
  EXPECT_EQ(m[0].distance, 10);
  // Query b: best is train 1 at 70 > max_distance: no match; with max 80 it matches.
  EXPECT_TRUE(match_descriptors(std::vector<Descriptor>{b}, train, opt).empty());
  opt.max_distance = 80;
  m = match_descriptors(std::vector<Descriptor>{b}, train, opt);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].train_index, 1);
  // Two queries wanting the same train: the closer one keeps it.
  opt = MatchOptions{};
  opt.ratio = 1.0f;
  m = match_descriptors(std::vector<Descriptor>{flip(a, 3), a}, std::vector<Descriptor>{a}, opt);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].query_index, 1);
  EXPECT_EQ(m[0].distance, 0);
  EXPECT_TRUE(match_descriptors({}, train, opt).empty());
}

// Fraction of matches consistent with uv_train = f(uv_query) within tol px (scaled by octave).
template <typename F>
double consistent_fraction(const OrbFeatures& q, const OrbFeatures& t,
                           const std::vector<Match>& matches, F f, float tol_px) {
  int good = 0;
  for (const Match& m : matches) {
    const Keypoint& kq = q.keypoints[m.query_index];
    const Keypoint& kt = t.keypoints[m.train_index];
    const float s = std::pow(1.2f, static_cast<float>(kq.octave));
    if ((f(kq.uv) - kt.uv).norm() <= tol_px * s) ++good;
  }
  return matches.empty() ? 0.0 : static_cast<double>(good) / matches.size();
}

TEST(MatchFeatures, RecoversAKnownShift) {
  const cv::Mat big = testing::textured_image(700, 540, 3);
  const cv::Mat a = big(cv::Rect(20, 20, 640, 480)).clone();
  const cv::Mat b = big(cv::Rect(33, 27, 640, 480)).clone();  // content moves by (-13, -7)
  OrbExtractor orb;
  const OrbFeatures fa = orb.extract(testing::to_gray_image(a));
  const OrbFeatures fb = orb.extract(testing::to_gray_image(b));
  const auto matches = match_features(fa, fb);
  EXPECT_GE(matches.size(), 400u);
  const double ok = consistent_fraction(
      fa, fb, matches,
      [](const Eigen::Vector2f& p) { return Eigen::Vector2f(p.x() - 13, p.y() - 7); }, 2.0f);
  EXPECT_GE(ok, 0.95);
}

TEST(MatchFeatures, RecoversAKnownRotationAndTheOrientationCheckKeepsIt) {
  const cv::Mat a = testing::textured_image(640, 480, 5);
  const cv::Point2f c(319.5f, 239.5f);
  const double angle_deg = 30.0;  // OpenCV: positive = counter-clockwise on screen
  const cv::Mat rot = cv::getRotationMatrix2D(c, angle_deg, 1.0);
  cv::Mat b;
  cv::warpAffine(a, b, rot, a.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(128));
  OrbExtractor orb;
  const OrbFeatures fa = orb.extract(testing::to_gray_image(a));
  const OrbFeatures fb = orb.extract(testing::to_gray_image(b));
  auto map = [&rot](const Eigen::Vector2f& p) {
    return Eigen::Vector2f(static_cast<float>(rot.at<double>(0, 0) * p.x() +
                                              rot.at<double>(0, 1) * p.y() + rot.at<double>(0, 2)),
                           static_cast<float>(rot.at<double>(1, 0) * p.x() +
                                              rot.at<double>(1, 1) * p.y() + rot.at<double>(1, 2)));
  };
  const auto matches = match_features(fa, fb);
  EXPECT_GE(matches.size(), 200u);
  EXPECT_GE(consistent_fraction(fa, fb, matches, map, 2.5f), 0.9);
  // Keypoint angles turn by -30 degrees (image y is down): the check keeps the good ones.
  int near_minus_30 = 0;
  for (const Match& m : matches) {
    float d = fb.keypoints[m.train_index].angle_deg - fa.keypoints[m.query_index].angle_deg;
    d = std::fmod(d + 540.0f, 360.0f) - 180.0f;
    if (std::abs(d + 30.0f) < 10.0f) ++near_minus_30;
  }
  EXPECT_GE(near_minus_30, static_cast<int>(0.85 * matches.size()));
  MatchOptions opt;
  opt.check_orientation = true;
  const auto checked = match_features(fa, fb, opt);
  // The check keeps nearly all the matches consistent with the rotation and drops the rest.
  const double before = consistent_fraction(fa, fb, matches, map, 2.5f) * matches.size();
  const double after = consistent_fraction(fa, fb, checked, map, 2.5f) * checked.size();
  // Measured: 279 of 330 kept (3 bins of 12 degrees miss the tails of the angle error).
  EXPECT_GE(after, 0.8 * before);
  EXPECT_GE(consistent_fraction(fa, fb, checked, map, 2.5f),
            consistent_fraction(fa, fb, matches, map, 2.5f));
}

TEST(FilterByOrientation, KeepsTheDominantRotation) {
  // 30 matches rotate by 40 degrees (bin 3), 2 by 200 (bin 16): the small bin holds less
  // than a tenth of the largest, so ORB-SLAM2's rule drops it even though 3 bins are kept.
  std::vector<Keypoint> q(32);
  std::vector<Keypoint> t(32);
  std::vector<Match> matches;
  for (int i = 0; i < 32; ++i) {
    q[i].angle_deg = 5.0f * i;
    t[i].angle_deg = std::fmod(5.0f * i + (i < 30 ? 40.5f : 200.5f), 360.0f);
    matches.push_back({i, i, 0});
  }
  auto kept = filter_by_orientation(matches, q, t, 3);
  ASSERT_EQ(kept.size(), 30u);
  for (const Match& m : kept) EXPECT_LT(m.query_index, 30);
  // With 4 off (over a tenth) the second bin is kept too.
  for (int i = 26; i < 30; ++i) t[i].angle_deg = std::fmod(5.0f * i + 200.5f, 360.0f);
  kept = filter_by_orientation(matches, q, t, 3);
  EXPECT_EQ(kept.size(), 32u);
  EXPECT_EQ(filter_by_orientation(matches, q, t, 1).size(), 26u);
}

TEST(KeypointGrid, RadiusSearchEqualsBruteForce) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> ux(-20.0f, 660.0f);  // some outside the image
  std::uniform_real_distribution<float> uy(-20.0f, 500.0f);
  std::uniform_int_distribution<int> oct(0, 7);
  std::vector<Keypoint> kps(3000);
  for (auto& k : kps) {
    k.uv = Eigen::Vector2f(ux(rng), uy(rng));
    k.octave = oct(rng);
  }
  // Exact duplicates and points on cell borders.
  kps[1].uv = kps[0].uv;
  kps[2].uv = Eigen::Vector2f(32.0f, 48.0f);
  KeypointGrid grid;
  grid.build(kps, 640, 480, 16.0f);
  std::uniform_real_distribution<float> ur(0.0f, 60.0f);
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector2f c(ux(rng), uy(rng));
    const float r = trial == 0 ? 0.0f : ur(rng);
    const int lo = oct(rng);
    const int hi = trial % 3 == 0 ? -1 : std::max(lo, oct(rng));
    std::vector<int> expected;
    for (int i = 0; i < static_cast<int>(kps.size()); ++i) {
      if (kps[i].octave < lo || (hi >= 0 && kps[i].octave > hi)) continue;
      if ((kps[i].uv - c).squaredNorm() <= r * r) expected.push_back(i);
    }
    ASSERT_EQ(grid.query(c, r, lo, hi), expected) << "trial " << trial;
  }
  // The grid finds the exact point itself at radius 0.
  EXPECT_EQ(grid.query(kps[2].uv, 0.0f), std::vector<int>{2});
  EXPECT_THROW(grid.build(kps, 0, 480), std::invalid_argument);
}

TEST(MatchByProjection, FindsShiftedKeypointsAndRespectsWindowAndOctaves) {
  const cv::Mat big = testing::textured_image(700, 540, 9);
  const cv::Mat a = big(cv::Rect(20, 20, 640, 480)).clone();
  const cv::Mat b = big(cv::Rect(30, 24, 640, 480)).clone();  // content moves by (-10, -4)
  OrbExtractor orb;
  const OrbFeatures fa = orb.extract(testing::to_gray_image(a));
  const OrbFeatures fb = orb.extract(testing::to_gray_image(b));
  KeypointGrid grid;
  grid.build(fb.keypoints, 640, 480);
  std::vector<ProjectionQuery> queries;
  for (std::size_t i = 0; i < fa.size(); ++i) {
    ProjectionQuery pq;
    pq.uv = fa.keypoints[i].uv + Eigen::Vector2f(-10.0f + 1.5f, -4.0f - 1.0f);  // 1.8 px off
    pq.descriptor = fa.descriptors[i];
    pq.predicted_octave = fa.keypoints[i].octave;
    queries.push_back(pq);
  }
  // Truth: the keypoints of b at the shifted position of a's (within 2 px of their coarser
  // level, octaves at most 1 apart). Not all of a's are re-detected in b (the quadtree cells
  // are anchored to the image, so a shift changes which corner wins a cell).
  auto is_true = [&](std::size_t i, int j) {
    const Keypoint& ka = fa.keypoints[i];
    const Keypoint& kb = fb.keypoints[j];
    const float s = orb.pyramid().scale_factors[std::max(ka.octave, kb.octave)];
    return std::abs(ka.octave - kb.octave) <= 1 &&
           (kb.uv - (ka.uv - Eigen::Vector2f(10.0f, 4.0f))).norm() <= 2.0f * s;
  };
  int repeatable = 0;
  for (std::size_t i = 0; i < fa.size(); ++i) {
    for (int j = 0; j < static_cast<int>(fb.size()); ++j) {
      if (is_true(i, j)) {
        ++repeatable;
        break;
      }
    }
  }
  ASSERT_GE(repeatable, static_cast<int>(0.4 * fa.size()));
  std::vector<int> distances;
  const auto result = match_by_projection(queries, fb, grid, orb.pyramid(), {}, &distances);
  ASSERT_EQ(result.size(), queries.size());
  int matched = 0;
  int correct = 0;
  std::vector<int> used(fb.size(), 0);
  for (std::size_t i = 0; i < result.size(); ++i) {
    if (result[i] < 0) {
      EXPECT_EQ(distances[i], -1);
      continue;
    }
    ++matched;
    ++used[result[i]];
    const Keypoint& kb = fb.keypoints[result[i]];
    EXPECT_LE(distances[i], 64);
    EXPECT_EQ(distances[i], hamming_distance(queries[i].descriptor, fb.descriptors[result[i]]));
    EXPECT_LE(std::abs(kb.octave - queries[i].predicted_octave), 1);
    const float radius = 15.0f * orb.pyramid().scale_factors[queries[i].predicted_octave];
    EXPECT_LE((kb.uv - queries[i].uv).norm(), radius + 1e-3f);
    correct += is_true(i, result[i]) ? 1 : 0;
  }
  for (const int u : used) EXPECT_LE(u, 1);
  // Measured (seed 9): 469 of 650 repeatable found, 469 of 497 matches right. Of the missed,
  // ~100 have descriptors > 64 bits apart (the shift resamples the upper levels differently)
  // and most others are the same corner detected on two levels of a, which can both own only
  // one keypoint of b. The wrong ones are a neighbouring corner of the same blob a few px away
  // (distance 45..64) where the true corner was not re-detected: the tracker's pose
  // optimization rejects those as outliers.
  EXPECT_GE(correct, static_cast<int>(0.65 * repeatable));
  EXPECT_GE(correct, static_cast<int>(0.9 * matched));

  // Predicted far from the truth (a window that excludes it): no wrong match creeps in at
  // this descriptor threshold beyond a few.
  for (auto& q : queries) q.uv += Eigen::Vector2f(200.0f, 0.0f);
  const auto far = match_by_projection(queries, fb, grid, orb.pyramid());
  const int far_matched =
      static_cast<int>(std::count_if(far.begin(), far.end(), [](int r) { return r >= 0; }));
  EXPECT_LT(far_matched, static_cast<int>(0.05 * fa.size()));
}

TEST(MatchByProjection, ConflictGoesToTheCloserDescriptorAndOctaveWindowFilters) {
  OrbFeatures frame;
  Keypoint k;
  k.uv = Eigen::Vector2f(100.0f, 100.0f);
  k.octave = 0;
  frame.keypoints.push_back(k);
  frame.descriptors.push_back(with_bits({1, 2, 3, 4}));
  KeypointGrid grid;
  grid.build(frame.keypoints, 640, 480);
  const ScalePyramid pyr = ScalePyramid::make(8, 1.2f);
  std::vector<ProjectionQuery> q(3);
  q[0].uv = Eigen::Vector2f(102.0f, 101.0f);
  q[0].descriptor = with_bits({1, 2});  // distance 2
  q[1].uv = Eigen::Vector2f(99.0f, 100.0f);
  q[1].descriptor = with_bits({1, 2, 3});  // distance 1: wins
  q[2].uv = Eigen::Vector2f(100.0f, 100.0f);
  q[2].descriptor = with_bits({1, 2, 3, 4});  // distance 0, but predicted on octave 3
  q[2].predicted_octave = 3;
  const auto r = match_by_projection(q, frame, grid, pyr);
  EXPECT_EQ(r, (std::vector<int>{-1, 0, -1}));
  // Outside the radius: no match.
  q.resize(1);
  q[0].uv = Eigen::Vector2f(120.0f, 100.0f);
  EXPECT_EQ(match_by_projection(q, frame, grid, pyr), std::vector<int>{-1});
}

}  // namespace
}  // namespace slam::features
