#include "slam/features/orb.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "test_images.hpp"

namespace slam::features {
namespace {

TEST(ScalePyramid, FactorsAndSigmasFollowTheScale) {
  const ScalePyramid p = ScalePyramid::make(8, 1.2f);
  ASSERT_EQ(p.scale_factors.size(), 8u);
  for (int l = 0; l < 8; ++l) {
    const float s = std::pow(1.2f, static_cast<float>(l));
    EXPECT_NEAR(p.scale_factors[l], s, 1e-4f * s);
    EXPECT_NEAR(p.inv_scale_factors[l], 1.0f / s, 1e-5f);
    EXPECT_NEAR(p.level_sigma2[l], s * s, 1e-4f * s * s);
    EXPECT_NEAR(p.inv_level_sigma2[l] * p.level_sigma2[l], 1.0f, 1e-6f);
  }
  EXPECT_THROW(ScalePyramid::make(0, 1.2f), std::invalid_argument);
  EXPECT_THROW(ScalePyramid::make(8, 1.0f), std::invalid_argument);
}

TEST(ScalePyramid, PredictOctaveAsOrbSlam2) {
  const ScalePyramid p = ScalePyramid::make(8, 1.2f);
  // Same distance: same octave, on every octave.
  for (int l = 0; l < 8; ++l) EXPECT_EQ(p.predict_octave(2.0f, l, 2.0f), l);
  // 1.2^3 = 1.728 times closer: three octaves up (1.7 -> ceil(2.91) = 3).
  EXPECT_EQ(p.predict_octave(1.7f, 0, 1.0f), 3);
  // Farther than seen on level 0: level 0. Much closer: the top level.
  EXPECT_EQ(p.predict_octave(1.0f, 0, 3.0f), 0);
  EXPECT_EQ(p.predict_octave(10.0f, 0, 0.1f), 7);
}

TEST(OrbExtractor, TexturedImageGivesAboutNSpreadKeypointsOnAllLevels) {
  const cv::Mat img = testing::textured_image(640, 480, 1);
  OrbExtractor orb;
  const OrbFeatures f = orb.extract(testing::to_gray_image(img));
  ASSERT_EQ(f.keypoints.size(), f.descriptors.size());
  EXPECT_GE(f.size(), 900u);
  EXPECT_LE(f.size(), 1000u);
  // Spread: every cell of an 8 x 6 grid (80 px) holds keypoints, none more than 5% of them.
  std::vector<int> cells(48, 0);
  std::set<int> octaves;
  for (const Keypoint& k : f.keypoints) {
    ASSERT_GE(k.uv.x(), 0.0f);
    ASSERT_GE(k.uv.y(), 0.0f);
    ASSERT_LT(k.uv.x(), 640.0f);
    ASSERT_LT(k.uv.y(), 480.0f);
    ASSERT_GE(k.angle_deg, 0.0f);
    ASSERT_LT(k.angle_deg, 360.0f);
    ASSERT_NEAR(k.size_px, 31.0f * orb.pyramid().scale_factors[k.octave], 1e-3f);
    ++cells[std::min(static_cast<int>(k.uv.y() / 80), 5) * 8 +
            std::min(static_cast<int>(k.uv.x() / 80), 7)];
    octaves.insert(k.octave);
  }
  for (int c = 0; c < 48; ++c) {
    EXPECT_GT(cells[c], 0) << "cell " << c;
    EXPECT_LT(cells[c], static_cast<int>(f.size() / 20)) << "cell " << c;
  }
  EXPECT_EQ(octaves.size(), 8u);
}

TEST(OrbExtractor, KeypointsOfEveryLevelAreInLevel0PixelCentres) {
  // The image turned by 180 degrees: a corner at level-0 pixel (x, y) is at (W-1-x, H-1-y), on
  // every level (cv::resize maps pixel centres symmetrically), so a keypoint found in both must
  // satisfy x + x' = W - 1 and y + y' = H - 1 exactly. ORB-SLAM2's level-0 position x_l * 1.2^l
  // misses by 0.3-3 px on levels 1-7 (the half-pixel offset and the rounded level sizes), which
  // biased OMFF's poses (docs/omff.md, "Scale").
  const cv::Mat img = testing::textured_image(640, 480, 7, 1500);
  cv::Mat turned;
  cv::rotate(img, turned, cv::ROTATE_180);
  OrbOptions o;
  o.num_features = 3000;
  OrbExtractor orb(o);
  const OrbFeatures a = orb.extract(testing::to_gray_image(img));
  const OrbFeatures b = orb.extract(testing::to_gray_image(turned));
  std::vector<std::vector<float>> sum_x(8), sum_y(8);  // per level, x + x' - (W - 1)
  for (const Keypoint& ka : a.keypoints) {
    const Eigen::Vector2f mirrored(639.0f - ka.uv.x(), 479.0f - ka.uv.y());
    const Keypoint* best = nullptr;
    for (const Keypoint& kb : b.keypoints) {
      if (kb.octave != ka.octave) continue;
      if (!best || (kb.uv - mirrored).squaredNorm() < (best->uv - mirrored).squaredNorm()) best = &kb;
    }
    if (best == nullptr || (best->uv - mirrored).norm() > 4.0f) continue;
    sum_x[static_cast<std::size_t>(ka.octave)].push_back(ka.uv.x() + best->uv.x() - 639.0f);
    sum_y[static_cast<std::size_t>(ka.octave)].push_back(ka.uv.y() + best->uv.y() - 479.0f);
  }
  auto median = [](std::vector<float> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  for (int l = 0; l < 8; ++l) {
    const auto i = static_cast<std::size_t>(l);
    ASSERT_GE(sum_x[i].size(), 10u) << "level " << l;
    EXPECT_NEAR(median(sum_x[i]), 0.0f, 0.05f) << "level " << l;
    EXPECT_NEAR(median(sum_y[i]), 0.0f, 0.05f) << "level " << l;
  }
}

TEST(OrbExtractor, OrientationPointsToTheIntensityCentroid) {
  // A bright quadrant with its corner at (100, 100): the corner's intensity centroid lies in
  // the quadrant, so the angle is its diagonal (image axes, y down).
  struct Case {
    cv::Rect bright;
    float angle_deg;
  };
  const Case cases[] = {{cv::Rect(100, 100, 100, 100), 45.0f},
                        {cv::Rect(0, 100, 100, 100), 135.0f},
                        {cv::Rect(0, 0, 100, 100), 225.0f},
                        {cv::Rect(100, 0, 100, 100), 315.0f}};
  OrbOptions o;
  o.num_levels = 1;
  o.num_features = 10;
  OrbExtractor orb(o);
  for (const Case& c : cases) {
    cv::Mat img(200, 200, CV_8UC1, cv::Scalar(30));
    img(c.bright).setTo(cv::Scalar(220));
    // A perfectly sharp corner has equal FAST scores on its neighbours, which non-maximum
    // suppression removes all together; a camera's blur breaks the tie.
    cv::GaussianBlur(img, img, cv::Size(5, 5), 1.0);
    const OrbFeatures f = orb.extract(testing::to_gray_image(img));
    ASSERT_GE(f.size(), 1u) << c.angle_deg;
    const auto best = std::max_element(
        f.keypoints.begin(), f.keypoints.end(),
        [](const Keypoint& a, const Keypoint& b) { return a.response < b.response; });
    EXPECT_NEAR(best->uv.x(), 100.0f, 2.0f);
    EXPECT_NEAR(best->uv.y(), 100.0f, 2.0f);
    EXPECT_NEAR(best->angle_deg, c.angle_deg, 5.0f);
  }
}

TEST(OrbExtractor, BlackImageGivesNoKeypointsAndEmptyImageThrows) {
  OrbExtractor orb;
  GrayImage black;
  black.width = 640;
  black.height = 480;
  black.pixels.assign(640 * 480, 0);
  OrbFeatures f;
  f.keypoints.resize(3);  // stale contents are replaced
  f.descriptors.resize(3);
  orb.extract(black, &f);
  EXPECT_EQ(f.size(), 0u);
  EXPECT_EQ(f.descriptors.size(), 0u);
  EXPECT_THROW(orb.extract(GrayImage{}), std::invalid_argument);
  // A tiny image has no room for a patch: no keypoints, no crash.
  GrayImage tiny;
  tiny.width = 20;
  tiny.height = 20;
  tiny.pixels.assign(400, 100);
  EXPECT_EQ(orb.extract(tiny).size(), 0u);
}

TEST(OrbExtractor, OneExtractorServesFramesOfDifferentSizes) {
  // Odd sizes and a size change between calls: the pyramid buffers follow each frame.
  OrbExtractor orb;
  const OrbFeatures first =
      orb.extract(testing::to_gray_image(testing::textured_image(641, 479, 2)));
  const OrbFeatures small =
      orb.extract(testing::to_gray_image(testing::textured_image(333, 251, 3)));
  const OrbFeatures again =
      orb.extract(testing::to_gray_image(testing::textured_image(641, 479, 2)));
  EXPECT_GE(first.size(), 900u);
  EXPECT_GT(small.size(), 200u);
  for (const Keypoint& k : small.keypoints) {
    ASSERT_LT(k.uv.x(), 333.0f);
    ASSERT_LT(k.uv.y(), 251.0f);
  }
  // Deterministic: the same frame gives the same features.
  ASSERT_EQ(again.size(), first.size());
  for (std::size_t i = 0; i < first.size(); ++i) {
    ASSERT_EQ(again.keypoints[i].uv, first.keypoints[i].uv);
    ASSERT_EQ(again.descriptors[i], first.descriptors[i]);
  }
}

TEST(OrbExtractor, InvalidOptionsThrow) {
  OrbOptions o;
  o.num_features = 0;
  EXPECT_THROW(OrbExtractor{o}, std::invalid_argument);
  o = OrbOptions{};
  o.fast_threshold_min = 30;  // above fast_threshold
  EXPECT_THROW(OrbExtractor{o}, std::invalid_argument);
  o = OrbOptions{};
  o.scale_factor = 0.9f;
  EXPECT_THROW(OrbExtractor{o}, std::invalid_argument);
}

}  // namespace
}  // namespace slam::features
