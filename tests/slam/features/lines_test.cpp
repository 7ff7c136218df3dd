#include "slam/features/lines.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <utility>

#include "test_images.hpp"

namespace slam::features {
namespace {

// Whether a segment joins p and q (either way) with both ends within tol px.
bool joins(const LineSegment& s, const Eigen::Vector2f& p, const Eigen::Vector2f& q, float tol) {
  return ((s.start - p).norm() <= tol && (s.end - q).norm() <= tol) ||
         ((s.start - q).norm() <= tol && (s.end - p).norm() <= tol);
}

cv::Mat rectangle_image() {
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(60));
  cv::rectangle(img, cv::Point(150, 120), cv::Point(450, 360), cv::Scalar(200), cv::FILLED);
  return img;
}

void expect_rectangle_edges(const std::vector<LineSegment>& segs, float tol) {
  // The edge between the last pixel inside and the first outside: x = 149.5 / 450.5 etc.
  const Eigen::Vector2f tl(149.5f, 119.5f), tr(450.5f, 119.5f), br(450.5f, 360.5f),
      bl(149.5f, 360.5f);
  const std::pair<Eigen::Vector2f, Eigen::Vector2f> edges[4] = {
      {tl, tr}, {tr, br}, {br, bl}, {bl, tl}};
  for (const auto& [p, q] : edges) {
    int found = 0;
    for (const auto& s : segs) found += joins(s, p, q, tol) ? 1 : 0;
    EXPECT_EQ(found, 1) << "edge (" << p.transpose() << ") - (" << q.transpose() << ")";
  }
}

TEST(LineExtractor, RenderedRectangleGivesItsFourLines) {
  LineOptions o;
  o.detection_scale = 1.0f;  // full resolution
  o.descriptor_scale = 1.0f;
  LineExtractor lines(o);
  const LineFeatures f = lines.extract(testing::to_gray_image(rectangle_image()));
  ASSERT_EQ(f.segments.size(), 4u);
  ASSERT_EQ(f.descriptors.size(), 4u);
  // FLD puts the edge on an edge pixel (0.5 px from the true border) and loses 1-3 px at the
  // corners, where Canny bends.
  expect_rectangle_edges(f.segments, 3.0f);
  // Orientation convention: the bright inside is on the left of start -> end (y down), so
  // each normal (dy, -dx) points to the rectangle's centre.
  for (const auto& s : f.segments) {
    const Eigen::Vector2f d = (s.end - s.start).normalized();
    const Eigen::Vector2f left(d.y(), -d.x());
    EXPECT_GT(left.dot(Eigen::Vector2f(300.0f, 240.0f) - s.midpoint()), 0.0f);
  }
}

TEST(LineExtractor, HalfScaleDetectionGivesTheSameLinesLessPrecisely) {
  LineOptions o;  // the default: detection and LBD on half resolution
  ASSERT_EQ(o.detection_scale, 0.5f);
  LineExtractor lines(o);
  const auto segs = lines.detect(testing::to_gray_image(rectangle_image()));
  ASSERT_EQ(segs.size(), 4u);
  // Half the resolution: up to 3 half-scale pixels at the corners.
  expect_rectangle_edges(segs, 6.0f);
}

TEST(LineExtractor, MinimumLengthAndMaxLines) {
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(60));
  cv::rectangle(img, cv::Point(100, 100), cv::Point(500, 120), cv::Scalar(200), cv::FILLED);
  LineOptions o;
  o.min_length_px = 30.0f;
  const auto all = LineExtractor(o).detect(testing::to_gray_image(img));
  // Two long edges (400 px) kept; the 20 px ends dropped.
  ASSERT_EQ(all.size(), 2u);
  for (const auto& s : all) EXPECT_GT(s.length_px(), 390.0f);
  o.max_lines = 1;
  EXPECT_EQ(LineExtractor(o).detect(testing::to_gray_image(img)).size(), 1u);
}

TEST(LineExtractor, BorderMarginClipsSegmentsInsteadOfDroppingThem) {
  // A bright band from x = 0 to the right edge: its two horizontal edges run across the image.
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(60));
  cv::rectangle(img, cv::Point(0, 200), cv::Point(639, 260), cv::Scalar(200), cv::FILLED);
  LineOptions o;
  o.detection_scale = 1.0f;
  o.border_px = 40.0f;
  const auto segs = LineExtractor(o).detect(testing::to_gray_image(img));
  ASSERT_EQ(segs.size(), 2u);
  for (const auto& s : segs) {
    for (const Eigen::Vector2f& p : {s.start, s.end}) {
      EXPECT_GE(p.x(), 40.0f - 1e-3f);
      EXPECT_LE(p.x(), 599.0f + 1e-3f);
    }
    EXPECT_GT(s.length_px(), 540.0f);  // clipped to ~559 px, not dropped
  }
  // A margin that leaves less than min_length_px drops them: 640 - 2 * 200 = 240 < 300.
  o.border_px = 200.0f;
  o.min_length_px = 300.0f;
  EXPECT_TRUE(LineExtractor(o).detect(testing::to_gray_image(img)).empty());
}

TEST(LineExtractor, BlackImageGivesNoLinesAndEmptyImageThrows) {
  LineExtractor lines;
  GrayImage black;
  black.width = 640;
  black.height = 480;
  black.pixels.assign(640 * 480, 0);
  const LineFeatures f = lines.extract(black);
  EXPECT_TRUE(f.segments.empty());
  EXPECT_TRUE(f.descriptors.empty());
  EXPECT_THROW(lines.extract(GrayImage{}), std::invalid_argument);
  LineOptions bad;
  bad.detection_scale = 0.0f;
  EXPECT_THROW(LineExtractor{bad}, std::invalid_argument);
}

// A scene of many rectangles with different contrasts, so descriptors differ.
cv::Mat boxes_image(int w, int h) {
  cv::Mat img = testing::textured_image(w, h, 21, 300);
  std::mt19937 rng(4);
  std::uniform_int_distribution<int> ux(10, w - 140), uy(10, h - 120), us(40, 120), ug(0, 255);
  for (int i = 0; i < 14; ++i) {
    const cv::Point p(ux(rng), uy(rng));
    cv::rectangle(img, p, p + cv::Point(us(rng), us(rng)), cv::Scalar(ug(rng)), cv::FILLED);
  }
  return img;
}

// (detection and LBD scale, LBD band width)
class MatchLinesAtScale : public ::testing::TestWithParam<std::pair<float, int>> {};

TEST_P(MatchLinesAtScale, RecoversAKnownShift) {
  const cv::Mat big = boxes_image(700, 540);
  const cv::Mat a = big(cv::Rect(20, 20, 640, 480)).clone();
  const cv::Mat b = big(cv::Rect(28, 25, 640, 480)).clone();  // content moves by (-8, -5)
  LineOptions o;
  o.detection_scale = GetParam().first;
  o.descriptor_scale = GetParam().first;
  o.lbd_band_width_px = GetParam().second;
  LineExtractor lines(o);
  const LineFeatures fa = lines.extract(testing::to_gray_image(a));
  const LineFeatures fb = lines.extract(testing::to_gray_image(b));
  ASSERT_GE(fa.size(), 15u);
  const auto matches = match_lines(fa, fb);
  EXPECT_GE(matches.size(), fa.size() / 2);
  int good = 0;
  for (const Match& m : matches) {
    const LineSegment& sa = fa.segments[m.query_index];
    const LineSegment& sb = fb.segments[m.train_index];
    // Same infinite line after the shift: the shifted midpoint of a lies on b's line.
    const Eigen::Vector3f lb = sb.line_coefficients();
    const Eigen::Vector2f mid = sa.midpoint() - Eigen::Vector2f(8.0f, 5.0f);
    const bool on_line = std::abs(lb.x() * mid.x() + lb.y() * mid.y() + lb.z()) < 2.0f;
    const bool same_dir =
        (sa.end - sa.start).normalized().dot((sb.end - sb.start).normalized()) > 0.99f;
    good += (on_line && same_dir) ? 1 : 0;
  }
  EXPECT_GE(good, static_cast<int>(0.95 * matches.size()));
}

INSTANTIATE_TEST_SUITE_P(FullAndHalfResolution, MatchLinesAtScale,
                         ::testing::Values(std::make_pair(1.0f, 7), std::make_pair(0.5f, 7),
                                           std::make_pair(0.5f, 5)));

TEST(MatchLines, GeometricChecksRejectWrongAngleAndNoOverlap) {
  LineFeatures q;
  LineFeatures t;
  Descriptor d{};
  q.segments.push_back({Eigen::Vector2f(0, 0), Eigen::Vector2f(100, 0)});
  q.descriptors.push_back(d);
  // Train 0: same descriptor, perpendicular. Train 1: same, parallel but no overlap.
  // Train 2: parallel, overlapping, descriptor 20 bits away.
  t.segments.push_back({Eigen::Vector2f(50, -50), Eigen::Vector2f(50, 50)});
  t.segments.push_back({Eigen::Vector2f(200, 3), Eigen::Vector2f(300, 3)});
  t.segments.push_back({Eigen::Vector2f(30, 4), Eigen::Vector2f(120, 4)});
  t.descriptors = {d, d, d};
  for (int i = 0; i < 20; ++i) t.descriptors[2][i / 8] ^= static_cast<std::uint8_t>(1u << (i % 8));
  const auto m = match_lines(q, t);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].train_index, 2);
  EXPECT_EQ(m[0].distance, 20);
  // Reversed direction fails the angle check.
  std::swap(t.segments[2].start, t.segments[2].end);
  EXPECT_TRUE(match_lines(q, t).empty());
}

}  // namespace
}  // namespace slam::features
