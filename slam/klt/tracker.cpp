#include "slam/klt/tracker.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <stdexcept>
#include <string>

#include "slam/geometry/camera.hpp"
#include "harris.hpp"

namespace slam::klt {

const char* to_string(FrameStatus status) {
  switch (status) {
    case FrameStatus::kOk: return "ok";
    case FrameStatus::kTextureless: return "textureless";
    case FrameStatus::kBadImage: return "bad_image";
    case FrameStatus::kSizeMismatch: return "size_mismatch";
  }
  return "?";
}

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A read-only cv::Mat header over an api::Image's pixels (no copy).
cv::Mat wrap(const api::Image& image, int cv_type) {
  return cv::Mat(image.height, image.width, cv_type,
                 const_cast<std::uint8_t*>(image.data->data()), image.step);
}

// True when the buffer holds width x height pixels of its format at its step.
bool consistent(const api::Image& image) {
  if (image.empty() || image.width < 0 || image.height < 0) return false;
  const std::size_t row = static_cast<std::size_t>(image.width) *
                          static_cast<std::size_t>(api::bytes_per_pixel(image.format));
  if (row == 0 || image.step < row) return false;
  return image.data->size() >= image.step * static_cast<std::size_t>(image.height - 1) + row;
}

bool valid_depth(double d, double min_m, double max_m) {
  return std::isfinite(d) && d >= min_m && d <= max_m;
}

void validate(const TrackerOptions& o) {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("klt tracker: " + what);
  };
  if (o.max_features < 1) fail("max_features must be >= 1");
  if (!(o.min_distance_px > 0.0)) fail("min_distance_px must be > 0");
  if (!(o.refill_ratio > 0.0 && o.refill_ratio <= 1.0)) fail("refill_ratio must be in (0, 1]");
  if (o.grid_cols < 1 || o.grid_rows < 1) fail("grid_cols and grid_rows must be >= 1");
  if (!(o.harris_quality > 0.0 && o.harris_quality < 1.0)) fail("harris_quality must be in (0, 1)");
  if (!(o.min_harris_response >= 0.0)) fail("min_harris_response must be >= 0");
  if (o.harris_block_size < 3 || o.harris_block_size % 2 == 0) {
    fail("harris_block_size must be odd and >= 3");
  }
  if (o.klt_window_px < 5 || o.klt_window_px % 2 == 0) fail("klt_window_px must be odd and >= 5");
  if (o.klt_pyramid_levels < 0 || o.klt_pyramid_levels > 8) {
    fail("klt_pyramid_levels must be in [0, 8]");
  }
  if (o.klt_max_iterations < 1 || !(o.klt_epsilon_px > 0.0)) fail("bad KLT stop criteria");
  if (!(o.max_fb_error_px > 0.0)) fail("max_fb_error_px must be > 0");
  if (!(o.border_px >= 0.0)) fail("border_px must be >= 0");
  if (!(o.ransac_threshold_px > 0.0) || !(o.ransac_confidence > 0.0 && o.ransac_confidence < 1.0)) {
    fail("bad RANSAC threshold or confidence");
  }
  if (!(o.min_window_eigen_ratio >= 0.0 && o.min_window_eigen_ratio < 1.0)) {
    fail("min_window_eigen_ratio must be in [0, 1)");
  }
  if (o.occlusion_radius_px < 0 || !(o.occlusion_ratio > 0.0)) fail("bad occlusion limits");
  if (!(o.depth_edge_ratio > 0.0) || !(o.min_depth_m >= 0.0) || !(o.max_depth_m > o.min_depth_m)) {
    fail("bad depth limits");
  }
}

}  // namespace

double sample_depth_m(const api::Image& depth, const Eigen::Vector2d& uv_px, double edge_ratio,
                      double min_depth_m, double max_depth_m) {
  if (!consistent(depth)) return kNaN;
  const bool u16 = depth.format == api::PixelFormat::kDepthU16;
  if (!u16 && depth.format != api::PixelFormat::kDepthF32) return kNaN;
  if (u16 && !(depth.depth_scale > 0.0)) return kNaN;
  if (!uv_px.allFinite()) return kNaN;
  const long u0 = std::lround(uv_px.x());
  const long v0 = std::lround(uv_px.y());
  if (u0 < 0 || v0 < 0 || u0 >= depth.width || v0 >= depth.height) return kNaN;
  std::array<double, 9> values{};
  int n = 0;
  const std::uint8_t* base = depth.data->data();
  for (long v = std::max(0L, v0 - 1); v <= std::min<long>(depth.height - 1, v0 + 1); ++v) {
    const std::uint8_t* row = base + static_cast<std::size_t>(v) * depth.step;
    for (long u = std::max(0L, u0 - 1); u <= std::min<long>(depth.width - 1, u0 + 1); ++u) {
      double d;
      if (u16) {
        std::uint16_t raw;
        std::memcpy(&raw, row + 2 * u, sizeof raw);
        if (raw == 0) continue;
        d = raw / depth.depth_scale;
      } else {
        float raw;
        std::memcpy(&raw, row + 4 * u, sizeof raw);
        d = raw;
      }
      if (valid_depth(d, min_depth_m, max_depth_m)) values[static_cast<std::size_t>(n++)] = d;
    }
  }
  if (n == 0) return kNaN;
  std::sort(values.begin(), values.begin() + n);
  const double median =
      n % 2 == 1 ? values[static_cast<std::size_t>(n / 2)]
                 : 0.5 * (values[static_cast<std::size_t>(n / 2 - 1)] +
                          values[static_cast<std::size_t>(n / 2)]);
  if (values[static_cast<std::size_t>(n - 1)] - values[0] > edge_ratio * median) return kNaN;
  return median;
}

namespace internal {

void harris_response(const cv::Mat& gray, int block, double k, HarrisBuffers& b) {
  // cornerEigenValsVecs: Sobel scaled by 1 / (2^(3-1) * block * 255) for 8-bit input, the
  // products summed (not averaged) over the block, reflect-101 borders.
  const double scale = 1.0 / (4.0 * block * 255.0);
  cv::Sobel(gray, b.dx, CV_32F, 1, 0, 3, scale, 0, cv::BORDER_REFLECT_101);
  cv::Sobel(gray, b.dy, CV_32F, 0, 1, 3, scale, 0, cv::BORDER_REFLECT_101);
  cv::multiply(b.dx, b.dx, b.xx);
  cv::multiply(b.dx, b.dy, b.xy);
  cv::multiply(b.dy, b.dy, b.yy);
  const cv::Size box(block, block);
  cv::boxFilter(b.xx, b.sxx, CV_32F, box, cv::Point(-1, -1), false, cv::BORDER_REFLECT_101);
  cv::boxFilter(b.xy, b.sxy, CV_32F, box, cv::Point(-1, -1), false, cv::BORDER_REFLECT_101);
  cv::boxFilter(b.yy, b.syy, CV_32F, box, cv::Point(-1, -1), false, cv::BORDER_REFLECT_101);
  b.response.create(gray.size(), CV_32F);
  const float kf = static_cast<float>(k);
  for (int y = 0; y < gray.rows; ++y) {
    const float* a = b.sxx.ptr<float>(y);
    const float* m = b.sxy.ptr<float>(y);
    const float* c = b.syy.ptr<float>(y);
    float* r = b.response.ptr<float>(y);
    for (int x = 0; x < gray.cols; ++x) {
      r[x] = a[x] * c[x] - m[x] * m[x] - kf * (a[x] + c[x]) * (a[x] + c[x]);
    }
  }
}

}  // namespace internal

namespace {

// Depth (m) of pixel (u, v) of a kDepthU16 / kDepthF32 image; NaN when invalid.
double depth_at(const api::Image& depth, int u, int v, double min_m, double max_m) {
  const std::uint8_t* row = depth.data->data() + static_cast<std::size_t>(v) * depth.step;
  double d;
  if (depth.format == api::PixelFormat::kDepthU16) {
    std::uint16_t raw;
    std::memcpy(&raw, row + 2 * u, sizeof raw);
    if (raw == 0) return kNaN;
    d = raw / depth.depth_scale;
  } else {
    float raw;
    std::memcpy(&raw, row + 4 * u, sizeof raw);
    d = raw;
  }
  return valid_depth(d, min_m, max_m) ? d : kNaN;
}

// True when the valid depths around (u, v) spread more than ratio * the nearest of them.
bool occlusion_corner(const api::Image& depth, int u, int v, int r, double ratio, double min_m,
                      double max_m) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int y = std::max(0, v - r); y <= std::min(depth.height - 1, v + r); ++y) {
    for (int x = std::max(0, u - r); x <= std::min(depth.width - 1, u + r); ++x) {
      const double d = depth_at(depth, x, y, min_m, max_m);
      if (std::isnan(d)) continue;
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
  }
  return hi > lo && hi - lo > ratio * lo;
}

}  // namespace

class Tracker::Impl {
 public:
  Impl(const api::CameraIntrinsics& intrinsics, const TrackerOptions& options)
      : options_(options), camera_(intrinsics) {
    validate(options);
  }

  TrackedFrame track(const api::ImageFrame& frame);
  void reset() {
    tracks_.clear();
    have_previous_ = false;
  }
  const TrackerOptions& options() const { return options_; }

 private:
  Eigen::Vector2d normalized(const cv::Point2f& p) const {
    const api::CameraIntrinsics& k = camera_.intrinsics();
    const Eigen::Vector2d xd((p.x - k.cx) / k.fx, (p.y - k.cy) / k.fy);
    return camera_.has_distortion() ? camera_.undistort(xd) : xd;
  }
  // Undistorted pixel coordinates (normalized coordinates through the pinhole K): the points
  // RANSAC sees, so that its threshold is in pixels.
  cv::Point2f undistorted_px(const Eigen::Vector2d& xn) const {
    const api::CameraIntrinsics& k = camera_.intrinsics();
    return {static_cast<float>(k.fx * xn.x() + k.cx), static_cast<float>(k.fy * xn.y() + k.cy)};
  }
  bool inside(const cv::Point2f& p) const {
    const double b = options_.border_px;
    return std::isfinite(p.x) && std::isfinite(p.y) && p.x >= b && p.y >= b &&
           p.x <= camera_.intrinsics().width - 1 - b && p.y <= camera_.intrinsics().height - 1 - b;
  }
  void flow(const std::vector<cv::Mat>& previous, const std::vector<cv::Mat>& current,
            TrackerStats& stats);
  void detect(const cv::Mat& gray, const api::Image* depth, TrackerStats& stats);
  // True when the structure tensor over the flow window around (u, v) (from the Harris pass's
  // gradients) has eigenvalues within min_window_eigen_ratio of each other.
  bool corner_at_window_scale(int u, int v) const {
    const int r = options_.klt_window_px / 2;
    const cv::Mat& dx = harris_.dx;
    const cv::Mat& dy = harris_.dy;
    double a = 0.0, b = 0.0, c = 0.0;
    for (int y = std::max(0, v - r); y <= std::min(dx.rows - 1, v + r); ++y) {
      const float* gx = dx.ptr<float>(y);
      const float* gy = dy.ptr<float>(y);
      for (int x = std::max(0, u - r); x <= std::min(dx.cols - 1, u + r); ++x) {
        a += static_cast<double>(gx[x]) * gx[x];
        b += static_cast<double>(gx[x]) * gy[x];
        c += static_cast<double>(gy[x]) * gy[x];
      }
    }
    const double mean = 0.5 * (a + c);
    const double root = std::sqrt(0.25 * (a - c) * (a - c) + b * b);
    const double lmax = mean + root, lmin = mean - root;
    return lmax > 0.0 && lmin >= options_.min_window_eigen_ratio * lmax;
  }

  TrackerOptions options_;
  geometry::PinholeCamera camera_;
  std::vector<Track> tracks_;          // the latest frame's tracks
  std::uint64_t next_id_ = 1;
  // Every image-sized buffer is kept from frame to frame: allocating them anew costs thousands
  // of page faults per frame, which on a virtual machine was most of the tracker's time.
  std::array<std::vector<cv::Mat>, 2> pyramids_;  // with derivatives; [current_] is the newest
  int current_ = 0;
  bool have_previous_ = false;  // pyramids_[1 - current_] holds the previous frame
  cv::Mat gray_, mask_, dilated_;
  internal::HarrisBuffers harris_;
};

void Tracker::Impl::flow(const std::vector<cv::Mat>& previous, const std::vector<cv::Mat>& pyramid,
                         TrackerStats& stats) {
  const auto t0 = Clock::now();
  std::vector<cv::Point2f> p0, p1, p0_back;
  p0.reserve(tracks_.size());
  for (const Track& t : tracks_) {
    p0.emplace_back(static_cast<float>(t.uv_px.x()), static_cast<float>(t.uv_px.y()));
  }
  p1 = p0;
  std::vector<unsigned char> status, status_back;
  std::vector<float> err;
  const cv::Size win(options_.klt_window_px, options_.klt_window_px);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                  options_.klt_max_iterations, options_.klt_epsilon_px);
  cv::calcOpticalFlowPyrLK(previous, pyramid, p0, p1, status, err, win,
                           options_.klt_pyramid_levels, criteria, cv::OPTFLOW_USE_INITIAL_FLOW);
  // Backward from where the forward flow landed; a good track comes back where it started.
  p0_back = p1;
  std::vector<float> err_back;
  cv::calcOpticalFlowPyrLK(pyramid, previous, p1, p0_back, status_back, err_back, win,
                           options_.klt_pyramid_levels, criteria, cv::OPTFLOW_USE_INITIAL_FLOW);
  stats.flow_ms = ms_since(t0);

  std::vector<Track> kept;
  std::vector<cv::Point2f> from_u, to_u;
  kept.reserve(tracks_.size());
  for (std::size_t i = 0; i < tracks_.size(); ++i) {
    if (!status[i] || !status_back[i]) {
      ++stats.lost_flow;
      continue;
    }
    const double fb = std::hypot(p0_back[i].x - p0[i].x, p0_back[i].y - p0[i].y);
    if (!(fb <= options_.max_fb_error_px)) {
      ++stats.rejected_fb;
      continue;
    }
    if (!inside(p1[i])) {
      ++stats.rejected_border;
      continue;
    }
    Track t = tracks_[i];
    t.uv_px = Eigen::Vector2d(p1[i].x, p1[i].y);
    t.xy_normalized = normalized(p1[i]);
    ++t.age;
    from_u.push_back(undistorted_px(tracks_[i].xy_normalized));
    to_u.push_back(undistorted_px(t.xy_normalized));
    kept.push_back(t);
  }

  if (options_.ransac && static_cast<int>(kept.size()) >= std::max(8, options_.ransac_min_tracks)) {
    const auto t1 = Clock::now();
    std::vector<unsigned char> inlier;
    const cv::Mat F = cv::findFundamentalMat(from_u, to_u, cv::FM_RANSAC,
                                             options_.ransac_threshold_px,
                                             options_.ransac_confidence, 2000, inlier);
    if (!F.empty() && inlier.size() == kept.size()) {
      stats.ransac_ran = true;
      std::size_t n = 0;
      for (std::size_t i = 0; i < kept.size(); ++i) {
        if (inlier[i]) kept[n++] = kept[i];
      }
      stats.rejected_ransac = static_cast<int>(kept.size() - n);
      kept.resize(n);
    }
    stats.ransac_ms = ms_since(t1);
  }
  stats.tracked = static_cast<int>(kept.size());
  tracks_ = std::move(kept);
}

void Tracker::Impl::detect(const cv::Mat& gray, const api::Image* depth, TrackerStats& stats) {
  const int need = options_.max_features - static_cast<int>(tracks_.size());
  if (need <= 0 ||
      static_cast<double>(tracks_.size()) >= options_.refill_ratio * options_.max_features) {
    return;
  }
  const auto t0 = Clock::now();
  const int w = gray.cols, h = gray.rows;
  const int b = static_cast<int>(std::ceil(options_.border_px));
  if (w - 2 * b < 2 || h - 2 * b < 2) return;
  mask_.create(h, w, CV_8UC1);
  mask_.setTo(0);
  cv::Mat& mask = mask_;
  mask(cv::Rect(b, b, w - 2 * b, h - 2 * b)).setTo(255);
  const int radius = static_cast<int>(std::ceil(options_.min_distance_px));
  for (const Track& t : tracks_) {
    cv::circle(mask, cv::Point(static_cast<int>(std::lround(t.uv_px.x())),
                               static_cast<int>(std::lround(t.uv_px.y()))),
               radius, cv::Scalar(0), cv::FILLED);
  }
  // Harris corners as cv::goodFeaturesToTrack(useHarrisDetector) selects them (response above
  // quality * max, local 3x3 maxima, strongest first, min distance), with an absolute floor so
  // that camera noise on a textureless surface gives no corners.
  internal::harris_response(gray, options_.harris_block_size, options_.harris_k, harris_);
  const cv::Mat& response = harris_.response;
  double max_response = 0.0;
  cv::minMaxLoc(response, nullptr, &max_response, nullptr, nullptr, mask);
  const float threshold = static_cast<float>(
      std::max(options_.harris_quality * max_response, options_.min_harris_response));
  cv::dilate(response, dilated_, cv::Mat());
  const cv::Mat& dilated = dilated_;
  struct Candidate {
    float response;
    int x, y;
  };
  std::vector<Candidate> candidates;
  for (int y = b; y < h - b; ++y) {
    const float* r = response.ptr<float>(y);
    const float* d = dilated.ptr<float>(y);
    const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
    for (int x = b; x < w - b; ++x) {
      if (m[x] && r[x] > threshold && r[x] == d[x]) candidates.push_back({r[x], x, y});
    }
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& p, const Candidate& q) { return p.response > q.response; });
  std::vector<cv::Point2f> corners;
  corners.reserve(candidates.size());
  for (const Candidate& c : candidates) {
    corners.emplace_back(static_cast<float>(c.x), static_cast<float>(c.y));
  }
  // Minimum distance among the new corners: a grid of min_distance cells, 3x3 neighbourhood.
  const double min_d2 = options_.min_distance_px * options_.min_distance_px;
  const int gcell = std::max(1, static_cast<int>(options_.min_distance_px));
  const int gcols = (w + gcell - 1) / gcell, grows = (h + gcell - 1) / gcell;
  std::vector<std::vector<cv::Point2f>> accepted(static_cast<std::size_t>(gcols * grows));
  auto far_enough = [&](const cv::Point2f& p) {
    const int gx = static_cast<int>(p.x) / gcell, gy = static_cast<int>(p.y) / gcell;
    for (int yy = std::max(0, gy - 1); yy <= std::min(grows - 1, gy + 1); ++yy) {
      for (int xx = std::max(0, gx - 1); xx <= std::min(gcols - 1, gx + 1); ++xx) {
        for (const cv::Point2f& q : accepted[static_cast<std::size_t>(yy * gcols + xx)]) {
          const double dx = p.x - q.x, dy = p.y - q.y;
          if (dx * dx + dy * dy < min_d2) return false;
        }
      }
    }
    return true;
  };
  auto accept = [&](const cv::Point2f& p) {
    accepted[static_cast<std::size_t>((static_cast<int>(p.y) / gcell) * gcols +
                                      static_cast<int>(p.x) / gcell)]
        .push_back(p);
  };

  // Even spread: every grid cell first gets up to its share, then the strongest of the rest.
  const int cols = options_.grid_cols, rows = options_.grid_rows;
  const int share = (options_.max_features + cols * rows - 1) / (cols * rows);
  auto cell_of = [&](double x, double y) {
    const int c = std::clamp(static_cast<int>(x * cols / w), 0, cols - 1);
    const int r = std::clamp(static_cast<int>(y * rows / h), 0, rows - 1);
    return r * cols + c;
  };
  std::vector<int> count(static_cast<std::size_t>(cols * rows), 0);
  for (const Track& t : tracks_) ++count[static_cast<std::size_t>(cell_of(t.uv_px.x(), t.uv_px.y()))];
  std::vector<bool> taken(corners.size(), false);
  int added = 0;
  for (int pass = 0; pass < 2 && added < need; ++pass) {
    for (std::size_t i = 0; i < corners.size() && added < need; ++i) {
      if (taken[i]) continue;
      const std::size_t cell = static_cast<std::size_t>(cell_of(corners[i].x, corners[i].y));
      if (pass == 0 && count[cell] >= share) continue;
      taken[i] = true;
      if (!far_enough(corners[i])) continue;
      if (options_.min_window_eigen_ratio > 0.0 &&
          !corner_at_window_scale(static_cast<int>(corners[i].x), static_cast<int>(corners[i].y))) {
        ++stats.rejected_edge;
        continue;
      }
      if (depth && options_.occlusion_radius_px > 0 &&
          occlusion_corner(*depth, static_cast<int>(corners[i].x), static_cast<int>(corners[i].y),
                           options_.occlusion_radius_px, options_.occlusion_ratio,
                           options_.min_depth_m, options_.max_depth_m)) {
        ++stats.rejected_occlusion;
        continue;
      }
      accept(corners[i]);
      ++count[cell];
      ++added;
      Track t;
      t.id = next_id_++;
      t.uv_px = Eigen::Vector2d(corners[i].x, corners[i].y);
      t.xy_normalized = normalized(corners[i]);
      t.age = 0;
      tracks_.push_back(t);
    }
  }
  stats.detected = added;
  stats.detect_ms = ms_since(t0);
}

TrackedFrame Tracker::Impl::track(const api::ImageFrame& frame) {
  const auto t_start = Clock::now();
  TrackedFrame out;
  out.t = frame.t;
  TrackerStats& stats = out.stats;
  stats.previous = static_cast<int>(tracks_.size());

  const api::Image& color = frame.color;
  const bool format_ok = color.format == api::PixelFormat::kBgr8 ||
                         color.format == api::PixelFormat::kRgb8 ||
                         color.format == api::PixelFormat::kMono8;
  if (!format_ok || !consistent(color)) {
    stats.status = FrameStatus::kBadImage;
    stats.total_ms = ms_since(t_start);
    return out;
  }
  if (color.width != camera_.intrinsics().width || color.height != camera_.intrinsics().height) {
    stats.status = FrameStatus::kSizeMismatch;
    stats.total_ms = ms_since(t_start);
    return out;
  }

  auto t0 = Clock::now();
  cv::Mat gray;
  if (color.format == api::PixelFormat::kMono8) {
    gray = wrap(color, CV_8UC1);
  } else {
    cv::cvtColor(wrap(color, CV_8UC3), gray_,
                 color.format == api::PixelFormat::kBgr8 ? cv::COLOR_BGR2GRAY : cv::COLOR_RGB2GRAY);
    gray = gray_;
  }
  std::vector<cv::Mat>& pyramid = pyramids_[static_cast<std::size_t>(current_)];
  const std::vector<cv::Mat>& previous = pyramids_[static_cast<std::size_t>(1 - current_)];
  const cv::Size win(options_.klt_window_px, options_.klt_window_px);
  cv::buildOpticalFlowPyramid(gray, pyramid, win, options_.klt_pyramid_levels, true);
  // Texture, measured on the coarsest level (cheap; blurring keeps corners' contrast).
  cv::Scalar mean, stddev;
  cv::meanStdDev(pyramid[pyramid.size() >= 2 ? pyramid.size() - 2 : 0], mean, stddev);
  const bool textureless = !(stddev[0] >= options_.min_texture_stddev);
  stats.pyramid_ms = ms_since(t0);

  const api::Image& depth = frame.depth;
  const bool depth_ok = !depth.empty() && consistent(depth) &&
                        (depth.format == api::PixelFormat::kDepthU16 ||
                         depth.format == api::PixelFormat::kDepthF32) &&
                        (depth.format != api::PixelFormat::kDepthU16 || depth.depth_scale > 0.0) &&
                        depth.width == color.width && depth.height == color.height;
  stats.depth_ignored = !depth.empty() && !depth_ok;

  if (textureless) {
    // Nothing to track in a black or uniform image: every track is lost, nothing is detected.
    stats.status = FrameStatus::kTextureless;
    stats.lost_flow = static_cast<int>(tracks_.size());
    tracks_.clear();
  } else {
    if (!tracks_.empty() && have_previous_) flow(previous, pyramid, stats);
    else tracks_.clear();
    detect(gray, depth_ok ? &depth : nullptr, stats);
  }
  have_previous_ = !textureless;
  current_ = 1 - current_;

  for (Track& t : tracks_) {
    t.depth_m = depth_ok ? sample_depth_m(depth, t.uv_px, options_.depth_edge_ratio,
                                          options_.min_depth_m, options_.max_depth_m)
                         : kNaN;
    if (std::isfinite(t.depth_m)) ++stats.with_depth;
  }
  out.tracks = tracks_;
  stats.total_ms = ms_since(t_start);
  return out;
}

Tracker::Tracker(const api::CameraIntrinsics& intrinsics, const TrackerOptions& options)
    : impl_(std::make_unique<Impl>(intrinsics, options)) {}
Tracker::~Tracker() = default;
Tracker::Tracker(Tracker&&) noexcept = default;
Tracker& Tracker::operator=(Tracker&&) noexcept = default;

TrackedFrame Tracker::track(const api::ImageFrame& frame) { return impl_->track(frame); }
void Tracker::reset() { impl_->reset(); }
const TrackerOptions& Tracker::options() const { return impl_->options(); }

}  // namespace slam::klt
