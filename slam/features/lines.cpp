#include "slam/features/lines.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/line_descriptor.hpp>
#include <opencv2/ximgproc/fast_line_detector.hpp>
#include <stdexcept>

#include "cv_util.hpp"

namespace slam::features {

float LineSegment::angle_rad() const {
  const Eigen::Vector2f d = end - start;
  return std::atan2(d.y(), d.x());
}

Eigen::Vector3f LineSegment::line_coefficients() const {
  const Eigen::Vector2f d = end - start;
  const float len = d.norm();
  if (!(len > 0.0f)) return Eigen::Vector3f(0.0f, 0.0f, 0.0f);
  const Eigen::Vector2f n(-d.y() / len, d.x() / len);
  return Eigen::Vector3f(n.x(), n.y(), -n.dot(start));
}

namespace {

// Mean intensity difference (left - right of start -> end, image axes) over a few points of the
// segment, 2 px to each side.
float side_contrast(const cv::Mat& img, const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
  const Eigen::Vector2f d = (b - a).normalized();
  const Eigen::Vector2f left(d.y(), -d.x());  // with y down, (dy, -dx) is on the left hand
  float sum = 0.0f;
  int n = 0;
  constexpr int kSamples = 9;
  for (int i = 1; i <= kSamples; ++i) {
    const Eigen::Vector2f p = a + (b - a) * (static_cast<float>(i) / (kSamples + 1));
    const Eigen::Vector2f pl = p + 2.0f * left;
    const Eigen::Vector2f pr = p - 2.0f * left;
    const int xl = static_cast<int>(std::lround(pl.x()));
    const int yl = static_cast<int>(std::lround(pl.y()));
    const int xr = static_cast<int>(std::lround(pr.x()));
    const int yr = static_cast<int>(std::lround(pr.y()));
    if (xl < 0 || yl < 0 || xr < 0 || yr < 0 || xl >= img.cols || xr >= img.cols ||
        yl >= img.rows || yr >= img.rows) {
      continue;
    }
    sum += static_cast<float>(img.at<std::uint8_t>(yl, xl)) -
           static_cast<float>(img.at<std::uint8_t>(yr, xr));
    ++n;
  }
  return n > 0 ? sum / n : 0.0f;
}

// Liang-Barsky: clips the segment to the box [x0, x1] x [y0, y1]; false when nothing is left.
bool clip_segment(LineSegment* seg, float x0, float y0, float x1, float y1) {
  if (x1 < x0 || y1 < y0) return false;
  const Eigen::Vector2f d = seg->end - seg->start;
  float t0 = 0.0f;
  float t1 = 1.0f;
  const float p[4] = {-d.x(), d.x(), -d.y(), d.y()};
  const float q[4] = {seg->start.x() - x0, x1 - seg->start.x(), seg->start.y() - y0,
                      y1 - seg->start.y()};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0.0f) {
      if (q[i] < 0.0f) return false;  // parallel to this edge and outside it
      continue;
    }
    const float t = q[i] / p[i];
    if (p[i] < 0.0f) {
      t0 = std::max(t0, t);
    } else {
      t1 = std::min(t1, t);
    }
    if (t0 > t1) return false;
  }
  const Eigen::Vector2f a = seg->start;
  seg->start = a + t0 * d;
  seg->end = a + t1 * d;
  return true;
}

float wrap_angle(float a) {
  constexpr float kPi = std::numbers::pi_v<float>;
  while (a > kPi) a -= 2.0f * kPi;
  while (a <= -kPi) a += 2.0f * kPi;
  return a;
}

}  // namespace

struct LineExtractor::Impl {
  LineOptions options;
  cv::Ptr<cv::ximgproc::FastLineDetector> fld;
  cv::Ptr<cv::line_descriptor::BinaryDescriptor> lbd;
  // Scaled copies of the current image, by scale (detection and description share one when
  // their scales are equal). Valid only inside one extract() / detect() call.
  cv::Mat scaled_detect;
  cv::Mat scaled_describe;
  std::vector<cv::Vec4f> raw;
  std::vector<cv::line_descriptor::KeyLine> keylines;
  cv::Mat descriptors;

  explicit Impl(const LineOptions& o) : options(o) {
    if (!(o.min_length_px > 0.0f)) throw std::invalid_argument("LineOptions: min_length_px <= 0");
    if (!(o.detection_scale > 0.0f && o.detection_scale <= 1.0f)) {
      throw std::invalid_argument("LineOptions: detection_scale not in (0, 1]");
    }
    if (!(o.descriptor_scale > 0.0f && o.descriptor_scale <= 1.0f)) {
      throw std::invalid_argument("LineOptions: descriptor_scale not in (0, 1]");
    }
    if (o.max_lines < 0 || o.border_px < 0.0f) {
      throw std::invalid_argument("LineOptions: negative max_lines or border_px");
    }
    const auto length_threshold = static_cast<int>(std::floor(o.min_length_px * o.detection_scale));
    fld = cv::ximgproc::createFastLineDetector(
        std::max(length_threshold, 2), o.fld_distance_threshold_px, o.fld_canny_threshold_low,
        o.fld_canny_threshold_high, o.fld_canny_aperture, o.fld_merge);
    if (o.lbd_band_width_px < 1) throw std::invalid_argument("LineOptions: lbd_band_width_px < 1");
    cv::line_descriptor::BinaryDescriptor::Params params;
    params.widthOfBand_ = o.lbd_band_width_px;
    lbd = cv::line_descriptor::BinaryDescriptor::createBinaryDescriptor(params);
  }

  static void resize(const cv::Mat& full, float s, cv::Mat* out) {
    cv::resize(full, *out,
               cv::Size(std::max(1, static_cast<int>(std::lround(full.cols * s))),
                        std::max(1, static_cast<int>(std::lround(full.rows * s)))),
               0, 0, cv::INTER_AREA);
  }

  void detect(const GrayImage& image, std::vector<LineSegment>* out) {
    if (image.empty()) throw std::invalid_argument("LineExtractor: empty image");
    if (image.pixels.size() < static_cast<std::size_t>(image.width) * image.height) {
      throw std::invalid_argument("LineExtractor: pixel buffer smaller than the size");
    }
    out->clear();
    const cv::Mat full = internal::as_mat(image);
    const float s = options.detection_scale;
    if (s < 1.0f) {
      resize(full, s, &scaled_detect);
      fld->detect(scaled_detect, raw);
    } else {
      fld->detect(full, raw);
    }
    const float inv = 1.0f / s;
    const float b = options.border_px;
    const float w = static_cast<float>(image.width) - 1.0f;
    const float h = static_cast<float>(image.height) - 1.0f;
    for (const cv::Vec4f& l : raw) {
      // Pixel centres: x_full = (x_scaled + 0.5) / s - 0.5.
      LineSegment seg;
      seg.start = Eigen::Vector2f((l[0] + 0.5f) * inv - 0.5f, (l[1] + 0.5f) * inv - 0.5f);
      seg.end = Eigen::Vector2f((l[2] + 0.5f) * inv - 0.5f, (l[3] + 0.5f) * inv - 0.5f);
      // Clip to [b, w - b] x [b, h - b] (at least the image itself).
      if (!clip_segment(&seg, b, b, w - b, h - b)) continue;
      if (seg.length_px() < options.min_length_px) continue;
      // A fixed orientation convention: the brighter side on the left of start -> end.
      if (side_contrast(full, seg.start, seg.end) < 0.0f) std::swap(seg.start, seg.end);
      out->push_back(seg);
    }
    if (options.max_lines > 0 && static_cast<int>(out->size()) > options.max_lines) {
      std::nth_element(
          out->begin(), out->begin() + options.max_lines, out->end(),
          [](const LineSegment& a, const LineSegment& c) { return a.length_px() > c.length_px(); });
      out->resize(options.max_lines);
    }
  }

  void extract(const GrayImage& image, LineFeatures* out) {
    if (out == nullptr) throw std::invalid_argument("LineExtractor::extract: null output");
    detect(image, &out->segments);
    out->descriptors.clear();
    if (out->segments.empty()) return;
    // KeyLines on octave 0 of the (scaled) image LBD reads; class_id is the segment's index,
    // which BinaryDescriptor::compute uses to order its output rows.
    const float ds = options.descriptor_scale;
    cv::Mat describe_on = internal::as_mat(image);
    if (ds < 1.0f) {
      if (ds == options.detection_scale) {
        describe_on = scaled_detect;
      } else {
        resize(describe_on, ds, &scaled_describe);
        describe_on = scaled_describe;
      }
    }
    keylines.clear();
    const float max_dim = static_cast<float>(std::max(describe_on.cols, describe_on.rows));
    for (int i = 0; i < static_cast<int>(out->segments.size()); ++i) {
      const LineSegment& seg = out->segments[i];
      // Pixel centres: x_scaled = (x + 0.5) * s - 0.5.
      const Eigen::Vector2f a = (seg.start.array() + 0.5f) * ds - 0.5f;
      const Eigen::Vector2f b = (seg.end.array() + 0.5f) * ds - 0.5f;
      cv::line_descriptor::KeyLine kl;
      kl.startPointX = kl.sPointInOctaveX = a.x();
      kl.startPointY = kl.sPointInOctaveY = a.y();
      kl.endPointX = kl.ePointInOctaveX = b.x();
      kl.endPointY = kl.ePointInOctaveY = b.y();
      kl.lineLength = (b - a).norm();
      kl.angle = seg.angle_rad();
      kl.octave = 0;
      kl.class_id = i;
      kl.pt = cv::Point2f(0.5f * (a.x() + b.x()), 0.5f * (a.y() + b.y()));
      kl.response = kl.lineLength / max_dim;
      kl.size = std::abs((b.x() - a.x()) * (b.y() - a.y()));
      kl.numOfPixels = static_cast<int>(std::lround(kl.lineLength));
      keylines.push_back(kl);
    }
    lbd->compute(describe_on, keylines, descriptors);
    if (descriptors.rows != static_cast<int>(keylines.size()) || descriptors.cols != 32) {
      throw std::runtime_error("LineExtractor: LBD returned an unexpected descriptor matrix");
    }
    // Keep only the segments LBD described (it may drop some), in their original order.
    std::vector<LineSegment> described;
    described.reserve(keylines.size());
    out->descriptors.resize(keylines.size());
    for (int r = 0; r < static_cast<int>(keylines.size()); ++r) {
      described.push_back(out->segments[keylines[r].class_id]);
      std::memcpy(out->descriptors[r].data(), descriptors.ptr<std::uint8_t>(r), 32);
    }
    out->segments.swap(described);
  }
};

LineExtractor::LineExtractor(const LineOptions& options) : impl_(std::make_unique<Impl>(options)) {}
LineExtractor::~LineExtractor() = default;
LineExtractor::LineExtractor(LineExtractor&&) noexcept = default;
LineExtractor& LineExtractor::operator=(LineExtractor&&) noexcept = default;

void LineExtractor::extract(const GrayImage& image, LineFeatures* out) {
  impl_->extract(image, out);
}

LineFeatures LineExtractor::extract(const GrayImage& image) {
  LineFeatures out;
  impl_->extract(image, &out);
  return out;
}

std::vector<LineSegment> LineExtractor::detect(const GrayImage& image) {
  std::vector<LineSegment> out;
  impl_->detect(image, &out);
  return out;
}

const LineOptions& LineExtractor::options() const { return impl_->options; }

std::vector<Match> match_lines(const LineFeatures& query, const LineFeatures& train,
                               const LineMatchOptions& options) {
  std::vector<Match> matches;
  if (query.descriptors.size() != query.segments.size() ||
      train.descriptors.size() != train.segments.size()) {
    throw std::invalid_argument("match_lines: segments and descriptors differ in number");
  }
  constexpr int kNone = 1 << 20;
  const float max_mid2 = options.max_midpoint_distance_px * options.max_midpoint_distance_px;
  std::vector<int> dist(train.size());
  for (int q = 0; q < static_cast<int>(query.size()); ++q) {
    const LineSegment& sq = query.segments[q];
    const float lq = sq.length_px();
    if (!(lq > 0.0f)) continue;
    const Eigen::Vector2f dq = (sq.end - sq.start) / lq;
    const float aq = sq.angle_rad();
    int best = kNone;
    int second = kNone;
    int best_index = -1;
    hamming_distances(query.descriptors[q], train.descriptors, dist.data());
    for (int t = 0; t < static_cast<int>(train.size()); ++t) {
      const LineSegment& st = train.segments[t];
      if (std::abs(wrap_angle(st.angle_rad() - aq)) > options.max_angle_diff_rad) continue;
      if (max_mid2 > 0.0f && (st.midpoint() - sq.midpoint()).squaredNorm() > max_mid2) continue;
      // Overlap of the train segment's projection onto the query's line with the query.
      const float t0 = (st.start - sq.start).dot(dq);
      const float t1 = (st.end - sq.start).dot(dq);
      const float overlap = std::min(std::max(t0, t1), lq) - std::max(std::min(t0, t1), 0.0f);
      const float shorter = std::min(lq, st.length_px());
      if (!(overlap >= options.min_overlap_ratio * shorter)) continue;
      const int d = dist[t];
      if (d < best) {
        second = best;
        best = d;
        best_index = t;
      } else if (d < second) {
        second = d;
      }
    }
    if (best_index < 0 || best > options.max_distance) continue;
    if (options.ratio < 1.0f && second != kNone &&
        static_cast<float>(best) >= options.ratio * static_cast<float>(second)) {
      continue;
    }
    matches.push_back({q, best_index, best});
  }
  // One match per train segment: the smaller distance wins.
  std::vector<int> owner(train.size(), -1);
  for (int m = 0; m < static_cast<int>(matches.size()); ++m) {
    int& o = owner[matches[m].train_index];
    if (o < 0 || matches[m].distance < matches[o].distance) o = m;
  }
  std::vector<Match> kept;
  for (int m = 0; m < static_cast<int>(matches.size()); ++m) {
    if (owner[matches[m].train_index] == m) kept.push_back(matches[m]);
  }
  return kept;
}

}  // namespace slam::features
