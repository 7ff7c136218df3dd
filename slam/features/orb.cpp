#include "slam/features/orb.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "cv_util.hpp"

namespace slam::features {
namespace {

constexpr int kPatchSize = 31;
constexpr int kHalfPatch = 15;

// Distributes `kps` (level pixels, inside [x0, x1) x [y0, y1)) over a quadtree until it has
// about `wanted` leaves and keeps the strongest keypoint of each leaf, as ORB-SLAM2's
// DistributeOctTree. Writes the kept keypoints to `out`.
void distribute_quadtree(const std::vector<cv::KeyPoint>& kps, float x0, float y0, float x1,
                         float y1, int wanted, std::vector<cv::KeyPoint>* out) {
  out->clear();
  if (kps.empty() || wanted <= 0) return;
  struct Node {
    float x0, y0, x1, y1;
    std::vector<int> items;
  };
  std::vector<Node> nodes;
  const int n_ini = std::max(1, static_cast<int>(std::lround((x1 - x0) / (y1 - y0))));
  const float w_ini = (x1 - x0) / n_ini;
  nodes.resize(n_ini);
  for (int i = 0; i < n_ini; ++i) nodes[i] = {x0 + i * w_ini, y0, x0 + (i + 1) * w_ini, y1, {}};
  for (int k = 0; k < static_cast<int>(kps.size()); ++k) {
    const int i = std::clamp(static_cast<int>((kps[k].pt.x - x0) / w_ini), 0, n_ini - 1);
    nodes[i].items.push_back(k);
  }
  std::erase_if(nodes, [](const Node& n) { return n.items.empty(); });

  auto split = [&kps](Node&& n, std::vector<Node>* dst) {
    const float xm = 0.5f * (n.x0 + n.x1);
    const float ym = 0.5f * (n.y0 + n.y1);
    Node c[4] = {{n.x0, n.y0, xm, ym, {}},
                 {xm, n.y0, n.x1, ym, {}},
                 {n.x0, ym, xm, n.y1, {}},
                 {xm, ym, n.x1, n.y1, {}}};
    for (const int k : n.items) {
      const int q = (kps[k].pt.x >= xm ? 1 : 0) + (kps[k].pt.y >= ym ? 2 : 0);
      c[q].items.push_back(k);
    }
    for (auto& child : c) {
      if (!child.items.empty()) dst->push_back(std::move(child));
    }
  };
  auto splittable = [](const Node& n) { return n.items.size() > 1 && n.x1 - n.x0 > 1.0f; };

  std::vector<Node> next;
  while (static_cast<int>(nodes.size()) < wanted) {
    int n_split = 0;
    for (const auto& n : nodes) n_split += splittable(n) ? 1 : 0;
    if (n_split == 0) break;
    next.clear();
    if (static_cast<int>(nodes.size()) + 3 * n_split <= wanted) {
      for (auto& n : nodes) {
        if (splittable(n)) {
          split(std::move(n), &next);
        } else {
          next.push_back(std::move(n));
        }
      }
      nodes.swap(next);
      continue;
    }
    // Last round: split the most populated nodes first until there are enough.
    std::sort(nodes.begin(), nodes.end(),
              [](const Node& a, const Node& b) { return a.items.size() > b.items.size(); });
    int count = static_cast<int>(nodes.size());
    for (auto& n : nodes) {
      if (count < wanted && splittable(n)) {
        const std::size_t before = next.size();
        split(std::move(n), &next);
        count += static_cast<int>(next.size() - before) - 1;
      } else {
        next.push_back(std::move(n));
      }
    }
    nodes.swap(next);
    break;
  }
  out->reserve(nodes.size());
  for (const auto& n : nodes) {
    int best = n.items.front();
    for (const int k : n.items) {
      if (kps[k].response > kps[best].response) best = k;
    }
    out->push_back(kps[best]);
  }
  if (static_cast<int>(out->size()) > wanted) {
    std::nth_element(
        out->begin(), out->begin() + wanted, out->end(),
        [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
    out->resize(wanted);
  }
}

}  // namespace

ScalePyramid ScalePyramid::make(int num_levels, float scale_factor) {
  if (num_levels < 1) throw std::invalid_argument("ScalePyramid: num_levels < 1");
  if (!(scale_factor > 1.0f)) throw std::invalid_argument("ScalePyramid: scale_factor <= 1");
  ScalePyramid p;
  p.num_levels = num_levels;
  p.scale_factor = scale_factor;
  for (int l = 0; l < num_levels; ++l) {
    const float s = l == 0 ? 1.0f : p.scale_factors.back() * scale_factor;
    p.scale_factors.push_back(s);
    p.inv_scale_factors.push_back(1.0f / s);
    p.level_sigma2.push_back(s * s);
    p.inv_level_sigma2.push_back(1.0f / (s * s));
  }
  return p;
}

int ScalePyramid::predict_octave(float reference_distance_m, int reference_octave,
                                 float current_distance_m) const {
  if (!(current_distance_m > 0.0f) || !(reference_distance_m > 0.0f)) return 0;
  const int ref = std::clamp(reference_octave, 0, num_levels - 1);
  const float max_distance = reference_distance_m * scale_factors[ref];
  const float levels = std::log(max_distance / current_distance_m) / std::log(scale_factor);
  // The small margin keeps an unchanged distance on its own level despite rounding.
  const int n = static_cast<int>(std::ceil(levels - 1e-4f));
  return std::clamp(n, 0, num_levels - 1);
}

struct OrbExtractor::Impl {
  OrbOptions options;
  ScalePyramid pyramid;
  std::vector<int> features_per_level;
  std::vector<int> umax;  // half-width of the circular patch on each row
  cv::Ptr<cv::ORB> describer;
  std::vector<cv::Mat> levels;
  std::vector<cv::KeyPoint> fast;
  std::vector<cv::KeyPoint> candidates;
  std::vector<cv::KeyPoint> kept;
  std::vector<int> cell_strong;
  cv::Mat descriptors;

  explicit Impl(const OrbOptions& o) : options(o) {
    if (o.num_features < 1) throw std::invalid_argument("OrbOptions: num_features < 1");
    if (o.fast_threshold < 1 || o.fast_threshold_min < 1 ||
        o.fast_threshold_min > o.fast_threshold) {
      throw std::invalid_argument("OrbOptions: need 1 <= fast_threshold_min <= fast_threshold");
    }
    if (o.cell_size_px < 8) throw std::invalid_argument("OrbOptions: cell_size_px < 8");
    if (o.edge_threshold_px < kHalfPatch + 1) {
      throw std::invalid_argument("OrbOptions: edge_threshold_px < 16 (the patch radius + 1)");
    }
    pyramid = ScalePyramid::make(o.num_levels, o.scale_factor);
    // Geometric share of the features per level (ORB-SLAM2): level l gets N0 / s^l.
    const float inv = 1.0f / o.scale_factor;
    float per_level =
        o.num_features * (1.0f - inv) / (1.0f - std::pow(inv, static_cast<float>(o.num_levels)));
    int sum = 0;
    for (int l = 0; l < o.num_levels - 1; ++l) {
      features_per_level.push_back(static_cast<int>(std::lround(per_level)));
      sum += features_per_level.back();
      per_level *= inv;
    }
    features_per_level.push_back(std::max(o.num_features - sum, 0));
    // Circular patch of radius 15 (symmetric under swapping x and y).
    for (int v = 0; v <= kHalfPatch; ++v) {
      int u = 0;
      while ((u + 1) * (u + 1) + v * v <= kHalfPatch * kHalfPatch + kHalfPatch) ++u;
      umax.push_back(u);
    }
    // One level at a time: cv::ORB only blurs the level and computes the steered BRIEF of the
    // keypoints given (their angles are kept; positions closer than edgeThreshold to the border
    // would be dropped, which the detection border already excludes).
    describer = cv::ORB::create(o.num_features, o.scale_factor, 1, o.edge_threshold_px, 0, 2,
                                cv::ORB::FAST_SCORE, kPatchSize, o.fast_threshold);
    levels.resize(o.num_levels);
  }

  float ic_angle(const cv::Mat& image, const cv::Point2f& pt) const {
    const int cx = cvRound(pt.x);
    const int cy = cvRound(pt.y);
    const auto step = static_cast<int>(image.step1());
    const std::uint8_t* center = image.ptr<std::uint8_t>(cy) + cx;
    int m01 = 0;
    int m10 = 0;
    for (int u = -kHalfPatch; u <= kHalfPatch; ++u) m10 += u * center[u];
    for (int v = 1; v <= kHalfPatch; ++v) {
      int v_sum = 0;
      const int d = umax[v];
      for (int u = -d; u <= d; ++u) {
        const int plus = center[u + v * step];
        const int minus = center[u - v * step];
        v_sum += plus - minus;
        m10 += u * (plus + minus);
      }
      m01 += v * v_sum;
    }
    return cv::fastAtan2(static_cast<float>(m01), static_cast<float>(m10));
  }

  // Gridded FAST with the fallback threshold, then the quadtree, on one level.
  void detect_level(int level) {
    const cv::Mat& img = levels[level];
    const int border = options.edge_threshold_px;
    kept.clear();
    const int x0 = border;
    const int y0 = border;
    const int x1 = img.cols - border;
    const int y1 = img.rows - border;
    if (x1 - x0 < 16 || y1 - y0 < 16) return;
    // One FAST pass at the low threshold over the detection area (+3 px for the circle). With
    // non-maximum suppression the corners a pass at the high threshold would give are exactly
    // those of this pass with a score >= the high threshold, so the per-cell choice below
    // equals running FAST twice per cell.
    const cv::Rect roi(x0 - 3, y0 - 3, x1 - x0 + 6, y1 - y0 + 6);
    cv::FAST(img(roi), fast, options.fast_threshold_min, true, cv::FastFeatureDetector::TYPE_9_16);
    const int cols = std::max(1, (x1 - x0) / options.cell_size_px);
    const int rows = std::max(1, (y1 - y0) / options.cell_size_px);
    const float cell_w = static_cast<float>(x1 - x0) / cols;
    const float cell_h = static_cast<float>(y1 - y0) / rows;
    cell_strong.assign(static_cast<std::size_t>(cols) * rows, 0);
    candidates.clear();
    auto cell_of = [&](const cv::KeyPoint& k) {
      const int cx = std::min(static_cast<int>((k.pt.x - x0) / cell_w), cols - 1);
      const int cy = std::min(static_cast<int>((k.pt.y - y0) / cell_h), rows - 1);
      return cy * cols + cx;
    };
    for (auto& k : fast) {
      k.pt.x += static_cast<float>(x0 - 3);
      k.pt.y += static_cast<float>(y0 - 3);
      if (k.pt.x < x0 || k.pt.y < y0 || k.pt.x >= x1 || k.pt.y >= y1) continue;
      candidates.push_back(k);
      if (k.response >= options.fast_threshold) cell_strong[cell_of(k)] = 1;
    }
    std::erase_if(candidates, [&](const cv::KeyPoint& k) {
      return k.response < options.fast_threshold && cell_strong[cell_of(k)] != 0;
    });
    distribute_quadtree(candidates, static_cast<float>(x0), static_cast<float>(y0),
                        static_cast<float>(x1), static_cast<float>(y1), features_per_level[level],
                        &kept);
  }

  void extract(const GrayImage& image, OrbFeatures* out) {
    if (out == nullptr) throw std::invalid_argument("OrbExtractor::extract: null output");
    if (image.empty()) throw std::invalid_argument("OrbExtractor::extract: empty image");
    if (image.pixels.size() < static_cast<std::size_t>(image.width) * image.height) {
      throw std::invalid_argument("OrbExtractor::extract: pixel buffer smaller than the size");
    }
    out->clear();
    levels[0] = internal::as_mat(image);
    for (int l = 1; l < options.num_levels; ++l) {
      const float s = pyramid.inv_scale_factors[l];
      const cv::Size size(static_cast<int>(std::lround(image.width * s)),
                          static_cast<int>(std::lround(image.height * s)));
      if (size.width < 2 * options.edge_threshold_px + 16 ||
          size.height < 2 * options.edge_threshold_px + 16) {
        levels[l] = cv::Mat();
        continue;
      }
      cv::resize(levels[l - 1], levels[l], size, 0, 0, cv::INTER_LINEAR);
    }
    for (int l = 0; l < options.num_levels; ++l) {
      if (levels[l].empty()) continue;
      detect_level(l);
      if (kept.empty()) continue;
      for (int i = 0; i < static_cast<int>(kept.size()); ++i) {
        kept[i].angle = ic_angle(levels[l], kept[i].pt);
        kept[i].octave = 0;
        kept[i].size = kPatchSize;
        kept[i].class_id = i;
      }
      describer->compute(levels[l], kept, descriptors);
      const float scale = pyramid.scale_factors[l];
      // Level l -> level 0 as cv::resize maps pixel centres: x_0 = (x_l + 0.5) W_0 / W_l - 0.5
      // (the chained resizes compose to this), with the level's rounded size, not scale^l.
      // ORB-SLAM2's x_l * scale^l is off by up to ~1.3 px on the top levels, towards the
      // top-left corner, by a different amount on every level (docs/omff.md).
      const float to_level0_x = static_cast<float>(image.width) / static_cast<float>(levels[l].cols);
      const float to_level0_y = static_cast<float>(image.height) / static_cast<float>(levels[l].rows);
      for (int r = 0; r < static_cast<int>(kept.size()); ++r) {
        const cv::KeyPoint& k = kept[r];
        Keypoint kp;
        kp.uv = Eigen::Vector2f((k.pt.x + 0.5f) * to_level0_x - 0.5f, (k.pt.y + 0.5f) * to_level0_y - 0.5f);
        kp.octave = l;
        kp.angle_deg = k.angle;
        kp.response = k.response;
        kp.size_px = kPatchSize * scale;
        out->keypoints.push_back(kp);
        Descriptor d;
        std::memcpy(d.data(), descriptors.ptr<std::uint8_t>(r), d.size());
        out->descriptors.push_back(d);
      }
    }
    levels[0] = cv::Mat();  // do not keep a view of the caller's pixels
  }
};

OrbExtractor::OrbExtractor(const OrbOptions& options) : impl_(std::make_unique<Impl>(options)) {}
OrbExtractor::~OrbExtractor() = default;
OrbExtractor::OrbExtractor(OrbExtractor&&) noexcept = default;
OrbExtractor& OrbExtractor::operator=(OrbExtractor&&) noexcept = default;

void OrbExtractor::extract(const GrayImage& image, OrbFeatures* out) { impl_->extract(image, out); }

OrbFeatures OrbExtractor::extract(const GrayImage& image) {
  OrbFeatures out;
  impl_->extract(image, &out);
  return out;
}

const ScalePyramid& OrbExtractor::pyramid() const { return impl_->pyramid; }
const OrbOptions& OrbExtractor::options() const { return impl_->options; }

}  // namespace slam::features
