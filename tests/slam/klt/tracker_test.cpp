#include "slam/klt/tracker.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <vector>

#include "slam/geometry/camera.hpp"

namespace slam::klt {
namespace {

constexpr int kW = 640;
constexpr int kH = 480;

api::CameraIntrinsics intrinsics(std::vector<double> distortion = {}) {
  api::CameraIntrinsics k;
  k.width = kW;
  k.height = kH;
  k.fx = k.fy = 615.0;
  k.cx = 319.5;
  k.cy = 239.5;
  k.distortion = std::move(distortion);
  return k;
}

struct Blob {
  double x, y, sigma, amplitude;
};

// Renders Gaussian blobs (each clipped at 4 sigma) on a gray background, shifted by (dx, dy):
// an exact sub-pixel translation, no resampling involved.
std::vector<float> render(const std::vector<Blob>& blobs, double dx, double dy, float background) {
  std::vector<float> img(static_cast<std::size_t>(kW * kH), background);
  for (const Blob& b : blobs) {
    const double cx = b.x + dx, cy = b.y + dy, r = 4.0 * b.sigma;
    for (int y = std::max(0, static_cast<int>(cy - r)); y <= std::min(kH - 1, static_cast<int>(cy + r)); ++y) {
      for (int x = std::max(0, static_cast<int>(cx - r)); x <= std::min(kW - 1, static_cast<int>(cx + r)); ++x) {
        const double d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
        img[static_cast<std::size_t>(y * kW + x)] +=
            static_cast<float>(b.amplitude * std::exp(-d2 / (2 * b.sigma * b.sigma)));
      }
    }
  }
  return img;
}

api::Image to_image(const std::vector<float>& gray, api::PixelFormat format) {
  const int bpp = api::bytes_per_pixel(format);
  auto data = std::make_shared<std::vector<std::uint8_t>>(static_cast<std::size_t>(kW * kH * bpp));
  for (std::size_t i = 0; i < gray.size(); ++i) {
    const auto v = static_cast<std::uint8_t>(std::clamp(std::lround(gray[i]), 0L, 255L));
    for (int c = 0; c < bpp; ++c) (*data)[i * static_cast<std::size_t>(bpp) + static_cast<std::size_t>(c)] = v;
  }
  api::Image image;
  image.width = kW;
  image.height = kH;
  image.format = format;
  image.step = static_cast<std::size_t>(kW * bpp);
  image.data = data;
  return image;
}

// A dense random texture of overlapping blobs, larger than the image so that shifts keep it full.
std::vector<Blob> texture(unsigned seed, int count = 1400) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(-60, kW + 60), uy(-60, kH + 60), us(1.5, 4.0),
      ua(-90, 90);
  std::vector<Blob> blobs;
  for (int i = 0; i < count; ++i) blobs.push_back({ux(rng), uy(rng), us(rng), ua(rng)});
  return blobs;
}

api::ImageFrame frame(double t_s, api::Image color, api::Image depth = {}) {
  api::ImageFrame f;
  f.t = api::Time::from_ns(static_cast<std::int64_t>(std::llround(t_s * 1e9)));
  f.color = std::move(color);
  f.depth = std::move(depth);
  return f;
}

std::map<std::uint64_t, Track> by_id(const TrackedFrame& f) {
  std::map<std::uint64_t, Track> m;
  for (const Track& t : f.tracks) m[t.id] = t;
  return m;
}

TEST(KltTracker, TranslationIsTrackedToATenthOfAPixelAndIdsPersist) {
  const std::vector<Blob> blobs = texture(1);
  Tracker tracker(intrinsics());
  const double step_x = 2.3, step_y = -1.7;  // px per frame, sub-pixel
  TrackedFrame previous = tracker.track(frame(0.0, to_image(render(blobs, 0, 0, 128), api::PixelFormat::kBgr8)));
  ASSERT_GE(previous.tracks.size(), 140u);
  std::set<std::uint64_t> first_ids;
  for (const Track& t : previous.tracks) first_ids.insert(t.id);
  int compared = 0, persisted_from_first = 0;
  double worst = 0.0;
  for (int k = 1; k <= 6; ++k) {
    const TrackedFrame cur = tracker.track(
        frame(k / 30.0, to_image(render(blobs, k * step_x, k * step_y, 128), api::PixelFormat::kBgr8)));
    EXPECT_EQ(cur.stats.status, FrameStatus::kOk);
    const auto prev = by_id(previous);
    for (const Track& t : cur.tracks) {
      auto it = prev.find(t.id);
      if (it == prev.end()) {
        EXPECT_EQ(t.age, 0);
        continue;
      }
      EXPECT_EQ(t.age, it->second.age + 1);
      const Eigen::Vector2d moved = t.uv_px - it->second.uv_px;
      const double err = (moved - Eigen::Vector2d(step_x, step_y)).norm();
      worst = std::max(worst, err);
      ++compared;
    }
    if (k == 6) {
      for (const Track& t : cur.tracks) persisted_from_first += first_ids.count(t.id) ? 1 : 0;
    }
    previous = cur;
  }
  EXPECT_GT(compared, 600);
  EXPECT_LT(worst, 0.1);
  // Most features survive six frames of pure translation (only those leaving the border go).
  EXPECT_GT(persisted_from_first, 100);
}

TEST(KltTracker, IdsAreUniqueAndNeverReused) {
  const std::vector<Blob> blobs = texture(2);
  Tracker tracker(intrinsics());
  std::uint64_t max_seen = 0;
  std::set<std::uint64_t> previous_ids, ever;
  for (int k = 0; k < 12; ++k) {
    // Large steps push features out of the image, so refills happen every frame.
    const TrackedFrame f = tracker.track(
        frame(k / 30.0, to_image(render(blobs, 6.0 * k, 0.0, 128), api::PixelFormat::kMono8)));
    std::set<std::uint64_t> ids;
    std::uint64_t max_before = max_seen;
    for (const Track& t : f.tracks) {
      EXPECT_TRUE(ids.insert(t.id).second) << "duplicate id " << t.id;
      if (!previous_ids.count(t.id)) {
        EXPECT_GT(t.id, max_before) << "id reused or out of order";
        EXPECT_FALSE(ever.count(t.id));
      }
      max_seen = std::max(max_seen, t.id);
      ever.insert(t.id);
    }
    previous_ids = ids;
  }
  EXPECT_GT(ever.size(), 160u);  // refills did happen
}

TEST(KltTracker, MinimumSpacingAndEvenSpreadHold) {
  const std::vector<Blob> blobs = texture(3);
  TrackerOptions o;
  o.min_distance_px = 30.0;
  Tracker tracker(intrinsics(), o);
  for (int k = 0; k < 5; ++k) {
    const TrackedFrame f = tracker.track(
        frame(k / 30.0, to_image(render(blobs, 3.0 * k, 1.0 * k, 128), api::PixelFormat::kBgr8)));
    ASSERT_GE(f.tracks.size(), 140u);
    EXPECT_LE(f.tracks.size(), 150u);
    for (std::size_t i = 0; i < f.tracks.size(); ++i) {
      for (std::size_t j = i + 1; j < f.tracks.size(); ++j) {
        // A little below 30 px: tracked features may come closer by their sub-pixel motion.
        EXPECT_GE((f.tracks[i].uv_px - f.tracks[j].uv_px).norm(), o.min_distance_px - 1.0);
      }
    }
    // Every cell of the 4 x 3 grid holds a fair share (~12) of the features.
    std::vector<int> cells(12, 0);
    for (const Track& t : f.tracks) {
      EXPECT_GE(t.uv_px.x(), o.border_px);
      EXPECT_LE(t.uv_px.x(), kW - 1 - o.border_px);
      ++cells[static_cast<std::size_t>(std::min(2, static_cast<int>(t.uv_px.y() * 3 / kH)) * 4 +
                                       std::min(3, static_cast<int>(t.uv_px.x() * 4 / kW)))];
    }
    for (int c : cells) EXPECT_GE(c, 6) << "frame " << k;
  }
}

TEST(KltTracker, RefillGoesToTheEmptyRegion) {
  // Texture only on the left half first; once the right half gets texture, new features land
  // there while the left ones are kept.
  std::vector<Blob> left;
  for (const Blob& b : texture(4)) {
    if (b.x < kW / 2 - 40) left.push_back(b);
  }
  Tracker tracker(intrinsics());
  const TrackedFrame a = tracker.track(frame(0.0, to_image(render(left, 0, 0, 128), api::PixelFormat::kMono8)));
  for (const Track& t : a.tracks) EXPECT_LT(t.uv_px.x(), kW / 2);
  ASSERT_GT(a.tracks.size(), 40u);
  const TrackedFrame b =
      tracker.track(frame(1 / 30.0, to_image(render(texture(4), 0, 0, 128), api::PixelFormat::kMono8)));
  int right = 0, kept = 0;
  const auto old = by_id(a);
  for (const Track& t : b.tracks) {
    if (t.uv_px.x() > kW / 2) ++right;
    if (old.count(t.id)) ++kept;
  }
  EXPECT_GT(right, 50);
  EXPECT_GT(kept, static_cast<int>(a.tracks.size()) * 8 / 10);
}

// Points in front of the camera, rendered as blobs at their projections, seen again after a known
// camera motion; a few are displaced off their epipolar line and must be rejected by RANSAC.
TEST(KltTracker, RansacRejectsTracksInconsistentWithTheCameraMotion) {
  const api::CameraIntrinsics k = intrinsics({-0.12, 0.05, 0.001, -0.0005, 0.0});
  const geometry::PinholeCamera camera(k);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> depth(2.0, 6.0), jitter(-6.0, 6.0);
  std::vector<Eigen::Vector3d> points;
  for (double v = 40; v < kH - 30; v += 52) {
    for (double u = 40; u < kW - 30; u += 52) {
      points.push_back(camera.unproject(Eigen::Vector2d(u + jitter(rng), v + jitter(rng)), depth(rng)));
    }
  }
  // Camera 2 relative to camera 1: 3 cm right, 2 cm forward, 0.4 deg about y.
  Eigen::Isometry3d T_c2_c1 = Eigen::Isometry3d::Identity();
  T_c2_c1.linear() = Eigen::AngleAxisd(0.007, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T_c2_c1.translation() = -Eigen::Vector3d(0.03, 0.0, 0.02);
  // Fundamental matrix of the undistorted pixels, to push outliers off their epipolar lines.
  const Eigen::Vector3d t = T_c2_c1.translation();
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Eigen::Matrix3d K;
  K << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1;
  const Eigen::Matrix3d F = K.inverse().transpose() * tx * T_c2_c1.linear() * K.inverse();

  std::vector<Blob> blobs1, blobs2;
  std::vector<Eigen::Vector2d> outliers2;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto uv1 = camera.project(points[i]);
    const auto uv2 = camera.project(T_c2_c1 * points[i]);
    ASSERT_TRUE(uv1 && uv2);
    Eigen::Vector2d p2 = *uv2;
    if (i % 10 == 3) {  // every tenth point moves 4 px off its epipolar line
      const Eigen::Vector2d x1 = K.block<2, 2>(0, 0) * (camera.undistort(Eigen::Vector2d(
                                     (uv1->x() - k.cx) / k.fx, (uv1->y() - k.cy) / k.fy))) +
                                 Eigen::Vector2d(k.cx, k.cy);
      const Eigen::Vector3d line = F * x1.homogeneous();
      p2 += 4.0 * Eigen::Vector2d(line.x(), line.y()).normalized();
      outliers2.push_back(p2);
    }
    blobs1.push_back({uv1->x(), uv1->y(), 3.0, 110.0});
    blobs2.push_back({p2.x(), p2.y(), 3.0, 110.0});
  }
  ASSERT_GE(outliers2.size(), 6u);
  TrackerOptions o;
  o.min_texture_stddev = 1.0;
  Tracker tracker(k, o);
  const TrackedFrame a = tracker.track(frame(0.0, to_image(render(blobs1, 0, 0, 60), api::PixelFormat::kMono8)));
  ASSERT_GE(a.tracks.size(), points.size() * 9 / 10);
  const TrackedFrame b = tracker.track(frame(0.1, to_image(render(blobs2, 0, 0, 60), api::PixelFormat::kMono8)));
  EXPECT_TRUE(b.stats.ransac_ran);
  EXPECT_GE(b.stats.rejected_ransac, static_cast<int>(outliers2.size()));
  EXPECT_LE(b.stats.rejected_ransac, static_cast<int>(outliers2.size()) + 3);
  const auto old = by_id(a);
  int inliers_kept = 0;
  for (const Track& tr : b.tracks) {
    if (!old.count(tr.id)) continue;  // a new corner, not a tracked one
    ++inliers_kept;
    for (const Eigen::Vector2d& q : outliers2) {
      EXPECT_GT((tr.uv_px - q).norm(), 8.0) << "outlier track " << tr.id << " survived RANSAC";
    }
  }
  EXPECT_GE(inliers_kept, static_cast<int>(points.size() - outliers2.size()) - 6);
}

TEST(KltTracker, WithoutRansacTheOutliersWouldSurvive) {
  // The same kind of scene with RANSAC off: the displaced blobs are tracked (the check above is
  // RANSAC's doing, not the flow's).
  std::vector<Blob> a, b;
  for (int i = 0; i < 60; ++i) {
    const double x = 50 + (i % 10) * 55, y = 50 + (i / 10) * 65;
    a.push_back({x, y, 3.0, 110.0});
    b.push_back({x + 3.0, y + (i % 10 == 3 ? 4.0 : 0.0), 3.0, 110.0});  // every tenth also 4 px down
  }
  TrackerOptions o;
  o.ransac = false;
  o.min_texture_stddev = 1.0;
  Tracker tracker(intrinsics(), o);
  const TrackedFrame fa = tracker.track(frame(0.0, to_image(render(a, 0, 0, 60), api::PixelFormat::kMono8)));
  const TrackedFrame fb = tracker.track(frame(0.1, to_image(render(b, 0, 0, 60), api::PixelFormat::kMono8)));
  EXPECT_FALSE(fb.stats.ransac_ran);
  EXPECT_EQ(fb.stats.rejected_ransac, 0);
  EXPECT_GE(fb.stats.tracked, static_cast<int>(fa.tracks.size()) - 2);
}

TEST(KltTracker, NormalizedCoordinatesUndoThePlumbBob) {
  const api::CameraIntrinsics k = intrinsics({-0.2, 0.08, 0.002, -0.001, 0.01});
  const geometry::PinholeCamera camera(k);
  Tracker tracker(k);
  const TrackedFrame f =
      tracker.track(frame(0.0, to_image(render(texture(6), 0, 0, 128), api::PixelFormat::kBgr8)));
  ASSERT_FALSE(f.tracks.empty());
  for (const Track& t : f.tracks) {
    const auto uv = camera.project(t.xy_normalized.homogeneous());
    ASSERT_TRUE(uv);
    EXPECT_LT((*uv - t.uv_px).norm(), 1e-3);
  }
}

TEST(KltTracker, BlackAndUniformImagesGiveNoTracksWithoutCrashing) {
  Tracker tracker(intrinsics());
  const TrackedFrame a =
      tracker.track(frame(0.0, to_image(render(texture(7), 0, 0, 128), api::PixelFormat::kBgr8)));
  ASSERT_GT(a.tracks.size(), 100u);
  const std::vector<float> black(static_cast<std::size_t>(kW * kH), 0.0f);
  const TrackedFrame b = tracker.track(frame(1 / 30.0, to_image(black, api::PixelFormat::kBgr8)));
  EXPECT_TRUE(b.tracks.empty());
  EXPECT_EQ(b.stats.status, FrameStatus::kTextureless);
  EXPECT_EQ(b.stats.lost_flow, static_cast<int>(a.tracks.size()));
  EXPECT_EQ(b.stats.detected, 0);
  const std::vector<float> gray(static_cast<std::size_t>(kW * kH), 200.0f);
  EXPECT_TRUE(tracker.track(frame(2 / 30.0, to_image(gray, api::PixelFormat::kMono8))).tracks.empty());
  // Texture again: fresh features with fresh ids.
  const TrackedFrame c =
      tracker.track(frame(3 / 30.0, to_image(render(texture(7), 0, 0, 128), api::PixelFormat::kBgr8)));
  ASSERT_GT(c.tracks.size(), 100u);
  std::uint64_t max_a = 0;
  for (const Track& t : a.tracks) max_a = std::max(max_a, t.id);
  for (const Track& t : c.tracks) {
    EXPECT_GT(t.id, max_a);
    EXPECT_EQ(t.age, 0);
  }
}

TEST(KltTracker, BadImagesAreReportedAndSkipped) {
  Tracker tracker(intrinsics());
  const std::vector<Blob> blobs = texture(8);
  const TrackedFrame a =
      tracker.track(frame(0.0, to_image(render(blobs, 0, 0, 128), api::PixelFormat::kBgr8)));
  ASSERT_GT(a.tracks.size(), 100u);
  // Empty image.
  EXPECT_EQ(tracker.track(frame(0.01, api::Image{})).stats.status, FrameStatus::kBadImage);
  // Depth passed as color.
  api::Image wrong = to_image(render(blobs, 0, 0, 128), api::PixelFormat::kMono8);
  wrong.format = api::PixelFormat::kDepthU16;
  wrong.width = kW / 2;
  EXPECT_EQ(tracker.track(frame(0.02, wrong)).stats.status, FrameStatus::kBadImage);
  // A buffer too small for its size.
  api::Image truncated = to_image(render(blobs, 0, 0, 128), api::PixelFormat::kMono8);
  truncated.height = kH * 2;
  EXPECT_EQ(tracker.track(frame(0.03, truncated)).stats.status, FrameStatus::kBadImage);
  // Another size than the intrinsics'.
  api::Image small = to_image(render(blobs, 0, 0, 128), api::PixelFormat::kMono8);
  small.width = kW / 2;
  const TrackedFrame s = tracker.track(frame(0.04, small));
  EXPECT_EQ(s.stats.status, FrameStatus::kSizeMismatch);
  EXPECT_TRUE(s.tracks.empty());
  // The tracker's state survived the skipped frames: the next good frame continues the tracks.
  const TrackedFrame b =
      tracker.track(frame(0.05, to_image(render(blobs, 1.0, 0.5, 128), api::PixelFormat::kBgr8)));
  EXPECT_GT(b.stats.tracked, static_cast<int>(a.tracks.size()) * 9 / 10);
}

TEST(KltTracker, RgbBgrAndMonoGiveTheSameTracks) {
  const std::vector<float> g = render(texture(9), 0, 0, 128);
  Tracker t1(intrinsics()), t2(intrinsics()), t3(intrinsics());
  const TrackedFrame a = t1.track(frame(0, to_image(g, api::PixelFormat::kBgr8)));
  const TrackedFrame b = t2.track(frame(0, to_image(g, api::PixelFormat::kRgb8)));
  const TrackedFrame c = t3.track(frame(0, to_image(g, api::PixelFormat::kMono8)));
  ASSERT_EQ(a.tracks.size(), b.tracks.size());
  ASSERT_EQ(a.tracks.size(), c.tracks.size());
  for (std::size_t i = 0; i < a.tracks.size(); ++i) {
    EXPECT_EQ(a.tracks[i].uv_px, b.tracks[i].uv_px);
    EXPECT_EQ(a.tracks[i].uv_px, c.tracks[i].uv_px);
  }
}

api::Image depth_image(const std::function<double(int u, int v)>& metres, api::PixelFormat format,
                       double scale = 5000.0) {
  api::Image d;
  d.width = kW;
  d.height = kH;
  d.format = format;
  d.depth_scale = scale;
  const int bpp = api::bytes_per_pixel(format);
  d.step = static_cast<std::size_t>(kW * bpp);
  auto data = std::make_shared<std::vector<std::uint8_t>>(d.step * kH);
  for (int v = 0; v < kH; ++v) {
    for (int u = 0; u < kW; ++u) {
      std::uint8_t* p = data->data() + static_cast<std::size_t>(v) * d.step + static_cast<std::size_t>(u * bpp);
      const double m = metres(u, v);
      if (format == api::PixelFormat::kDepthU16) {
        const auto raw = static_cast<std::uint16_t>(std::lround(m * scale));
        std::memcpy(p, &raw, 2);
      } else {
        const float f = static_cast<float>(m);
        std::memcpy(p, &f, 4);
      }
    }
  }
  d.data = data;
  return d;
}

TEST(KltTracker, DepthIsSampledPerTrackAndNaNOnDepthEdges) {
  // Left of column 320: 1.5 m; right: 4.0 m (a step); U16 and F32 must agree.
  const auto step = [](int u, int) { return u < 320 ? 1.5 : 4.0; };
  for (api::PixelFormat format : {api::PixelFormat::kDepthU16, api::PixelFormat::kDepthF32}) {
    TrackerOptions o;
    o.occlusion_radius_px = 0;  // keep the corners next to the step: their sampling is tested
    Tracker tracker(intrinsics(), o);
    const TrackedFrame f = tracker.track(frame(
        0.0, to_image(render(texture(10), 0, 0, 128), api::PixelFormat::kBgr8), depth_image(step, format)));
    ASSERT_GT(f.tracks.size(), 100u);
    int valid = 0;
    for (const Track& t : f.tracks) {
      const long u = std::lround(t.uv_px.x());
      if (u == 319 || u == 320) {
        EXPECT_TRUE(std::isnan(t.depth_m)) << "edge at u " << t.uv_px.x();
      } else {
        EXPECT_DOUBLE_EQ(t.depth_m, u < 320 ? 1.5 : 4.0) << t.uv_px.transpose();
        ++valid;
      }
    }
    EXPECT_EQ(f.stats.with_depth, valid);
    EXPECT_FALSE(f.stats.depth_ignored);
  }
}

TEST(KltTracker, CornersOnADepthDiscontinuityAreNotTaken) {
  // A vertical depth step at column 320 (1.5 m | 4 m) under a uniform texture: corners within
  // occlusion_radius_px of it would be occlusion corners in a real scene.
  const auto step = [](int u, int) { return u < 320 ? 1.5 : 4.0; };
  const api::Image depth = depth_image(step, api::PixelFormat::kDepthU16);
  auto near_step = [](const TrackedFrame& f) {
    int n = 0;
    for (const Track& t : f.tracks) n += std::abs(t.uv_px.x() - 319.5) <= 3.5 ? 1 : 0;
    return n;
  };
  // Corners along the step: a column of strong blobs centred on it.
  std::vector<Blob> blobs = texture(13);
  for (int v = 20; v < kH - 20; v += 35) blobs.push_back({319.5, static_cast<double>(v), 2.0, 120.0});
  const api::Image color = to_image(render(blobs, 0, 0, 128), api::PixelFormat::kBgr8);
  TrackerOptions off;
  off.occlusion_radius_px = 0;
  Tracker without(intrinsics(), off);
  const TrackedFrame a = without.track(frame(0.0, color, depth));
  ASSERT_GT(near_step(a), 3);  // the check below can fail
  EXPECT_EQ(a.stats.rejected_occlusion, 0);
  Tracker with(intrinsics());
  const TrackedFrame b = with.track(frame(0.0, color, depth));
  EXPECT_EQ(near_step(b), 0);
  EXPECT_GT(b.stats.rejected_occlusion, 3);
  EXPECT_GT(b.tracks.size(), 130u);
  // Without depth nothing can be told: the same corners are taken.
  Tracker color_only(intrinsics());
  EXPECT_EQ(near_step(color_only.track(frame(0.0, color))), near_step(a));
}

TEST(KltTracker, StairStepsOfAnAliasedEdgeAreNotCorners) {
  // A hard sloped edge (no anti-aliasing): every row step is a tiny corner at the Harris block's
  // 3 px, but over the flow window it is an edge along which KLT slides.
  std::vector<float> img(static_cast<std::size_t>(kW * kH), 60.0f);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      if (y > 0.12 * x + 180) img[static_cast<std::size_t>(y * kW + x)] = 200.0f;
    }
  }
  TrackerOptions off;
  off.min_window_eigen_ratio = 0.0;
  Tracker without(intrinsics(), off);
  const TrackedFrame a = without.track(frame(0.0, to_image(img, api::PixelFormat::kMono8)));
  ASSERT_GT(a.tracks.size(), 5u);  // the stair steps are Harris corners: the check can fail
  Tracker with(intrinsics());
  const TrackedFrame b = with.track(frame(0.0, to_image(img, api::PixelFormat::kMono8)));
  EXPECT_TRUE(b.tracks.empty()) << b.tracks.size() << " edge points taken";
  EXPECT_GE(b.stats.rejected_edge, static_cast<int>(a.tracks.size()));
}

TEST(KltTracker, ColorAloneGivesTracksWithoutDepth) {
  Tracker tracker(intrinsics());
  const TrackedFrame f =
      tracker.track(frame(0.0, to_image(render(texture(11), 0, 0, 128), api::PixelFormat::kBgr8)));
  ASSERT_GT(f.tracks.size(), 100u);
  for (const Track& t : f.tracks) EXPECT_TRUE(std::isnan(t.depth_m));
  EXPECT_EQ(f.stats.with_depth, 0);
  EXPECT_FALSE(f.stats.depth_ignored);
}

TEST(KltTracker, DepthOfAnotherSizeIsIgnored) {
  Tracker tracker(intrinsics());
  api::Image d = depth_image([](int, int) { return 2.0; }, api::PixelFormat::kDepthU16);
  d.width = kW / 2;
  const TrackedFrame f = tracker.track(
      frame(0.0, to_image(render(texture(12), 0, 0, 128), api::PixelFormat::kBgr8), d));
  EXPECT_EQ(f.stats.status, FrameStatus::kOk);
  EXPECT_TRUE(f.stats.depth_ignored);
  EXPECT_GT(f.tracks.size(), 100u);
  for (const Track& t : f.tracks) EXPECT_TRUE(std::isnan(t.depth_m));
}

TEST(SampleDepth, MedianOfValidNeighboursHolesAndRange) {
  // A 2.0 m plane with a hole at (100, 100), noise of 1 mm on (50, 50)'s neighbourhood.
  api::Image d = depth_image(
      [](int u, int v) {
        if (u == 100 && v == 100) return 0.0;
        if (u >= 200 && v >= 200 && u < 203 && v < 203) return 0.0;  // a 3x3 hole
        if (std::abs(u - 50) <= 1 && std::abs(v - 50) <= 1) return 2.0 + 0.001 * (u - 50);
        if (u > 400) return 12.0;  // beyond max_depth_m (10 m)
        return 2.0;
      },
      api::PixelFormat::kDepthU16);
  EXPECT_DOUBLE_EQ(sample_depth_m(d, {100.0, 100.0}), 2.0);  // nearest valid around a hole
  EXPECT_TRUE(std::isnan(sample_depth_m(d, {201.0, 201.0})));
  EXPECT_DOUBLE_EQ(sample_depth_m(d, {50.2, 49.8}), 2.0);  // the median, rounding to (50, 50)
  EXPECT_TRUE(std::isnan(sample_depth_m(d, {500.0, 100.0})));
  EXPECT_TRUE(std::isnan(sample_depth_m(d, {-2.0, 100.0})));
  EXPECT_TRUE(std::isnan(sample_depth_m(d, {100.0, kH + 3.0})));
  EXPECT_TRUE(std::isnan(sample_depth_m(d, {NAN, 10.0})));
  EXPECT_TRUE(std::isnan(sample_depth_m(api::Image{}, {10.0, 10.0})));
  // Image corner: only 4 neighbours exist.
  EXPECT_DOUBLE_EQ(sample_depth_m(d, {0.0, 0.0}), 2.0);
  // A NaN-carrying float image: NaNs are holes.
  api::Image f = depth_image([](int u, int) { return u % 2 ? NAN : 3.0; }, api::PixelFormat::kDepthF32);
  EXPECT_DOUBLE_EQ(sample_depth_m(f, {11.0, 11.0}), 3.0);
}

TEST(KltTracker, BadOptionsThrow) {
  TrackerOptions o;
  o.klt_window_px = 20;
  EXPECT_THROW(Tracker(intrinsics(), o), std::invalid_argument);
  o = TrackerOptions{};
  o.max_features = 0;
  EXPECT_THROW(Tracker(intrinsics(), o), std::invalid_argument);
  api::CameraIntrinsics k = intrinsics();
  k.fx = 0.0;
  EXPECT_THROW(Tracker(k, TrackerOptions{}), std::invalid_argument);
}

}  // namespace
}  // namespace slam::klt
