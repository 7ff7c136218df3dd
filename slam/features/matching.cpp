#include "slam/features/matching.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace slam::features {
namespace {

constexpr int kNoDistance = std::numeric_limits<int>::max();

// The distance loop, compiled twice: with the POPCNT instruction and portable. The project
// builds without -march flags, where std::popcount is a libgcc call.
[[gnu::always_inline]] inline void distances_body(const Descriptor& q, const Descriptor* train,
                                                  const int* indices, int n, int* out) {
  std::uint64_t a[4];
  std::memcpy(a, q.data(), 32);
  for (int i = 0; i < n; ++i) {
    const Descriptor& t = train[indices != nullptr ? indices[i] : i];
    std::uint64_t b[4];
    std::memcpy(b, t.data(), 32);
    out[i] = std::popcount(a[0] ^ b[0]) + std::popcount(a[1] ^ b[1]) + std::popcount(a[2] ^ b[2]) +
             std::popcount(a[3] ^ b[3]);
  }
}

void distances_portable(const Descriptor& q, const Descriptor* train, const int* indices, int n,
                        int* out) {
  distances_body(q, train, indices, n, out);
}

using DistancesFn = void (*)(const Descriptor&, const Descriptor*, const int*, int, int*);

#if defined(__x86_64__) && defined(__GNUC__)
[[gnu::target("popcnt")]] void distances_popcnt(const Descriptor& q, const Descriptor* train,
                                                const int* indices, int n, int* out) {
  distances_body(q, train, indices, n, out);
}
DistancesFn pick_distances() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("popcnt") ? distances_popcnt : distances_portable;
}
#else
DistancesFn pick_distances() { return distances_portable; }
#endif

DistancesFn distances_fn() {
  static const DistancesFn fn = pick_distances();
  return fn;
}

// Scratch distances of the calling thread.
std::vector<int>& scratch(std::size_t n) {
  thread_local std::vector<int> buffer;
  if (buffer.size() < n) buffer.resize(n);
  return buffer;
}

// Keeps, for every train index, only the match with the smallest distance (ties: lower query).
void resolve_train_conflicts(std::vector<Match>* matches, std::size_t train_size) {
  std::vector<int> owner(train_size, -1);
  for (int m = 0; m < static_cast<int>(matches->size()); ++m) {
    const Match& cur = (*matches)[m];
    int& o = owner[cur.train_index];
    if (o < 0 || cur.distance < (*matches)[o].distance) o = m;
  }
  std::vector<Match> kept;
  kept.reserve(matches->size());
  for (int m = 0; m < static_cast<int>(matches->size()); ++m) {
    if (owner[(*matches)[m].train_index] == m) kept.push_back((*matches)[m]);
  }
  matches->swap(kept);
}

}  // namespace

void hamming_distances(const Descriptor& query, std::span<const Descriptor> train, int* out) {
  distances_fn()(query, train.data(), nullptr, static_cast<int>(train.size()), out);
}

void hamming_distances(const Descriptor& query, std::span<const Descriptor> train,
                       std::span<const int> indices, int* out) {
  for (const int i : indices) {
    if (i < 0 || static_cast<std::size_t>(i) >= train.size()) {
      throw std::out_of_range("hamming_distances: index out of range");
    }
  }
  distances_fn()(query, train.data(), indices.data(), static_cast<int>(indices.size()), out);
}

std::vector<Match> match_descriptors(std::span<const Descriptor> query,
                                     std::span<const Descriptor> train,
                                     const MatchOptions& options) {
  std::vector<Match> matches;
  if (query.empty() || train.empty()) return matches;
  matches.reserve(query.size());
  std::vector<int>& dist = scratch(train.size());
  const DistancesFn distances = distances_fn();
  for (int q = 0; q < static_cast<int>(query.size()); ++q) {
    distances(query[q], train.data(), nullptr, static_cast<int>(train.size()), dist.data());
    int best = kNoDistance;
    int second = kNoDistance;
    int best_index = -1;
    for (int t = 0; t < static_cast<int>(train.size()); ++t) {
      const int d = dist[t];
      if (d < best) {
        second = best;
        best = d;
        best_index = t;
      } else if (d < second) {
        second = d;
      }
    }
    if (best > options.max_distance) continue;
    if (options.ratio < 1.0f && second != kNoDistance &&
        static_cast<float>(best) >= options.ratio * static_cast<float>(second)) {
      continue;
    }
    matches.push_back({q, best_index, best});
  }
  resolve_train_conflicts(&matches, train.size());
  return matches;
}

std::vector<Match> filter_by_orientation(const std::vector<Match>& matches,
                                         std::span<const Keypoint> query,
                                         std::span<const Keypoint> train, int bins_kept) {
  constexpr int kBins = 30;
  std::array<std::vector<int>, kBins> hist;
  for (int m = 0; m < static_cast<int>(matches.size()); ++m) {
    float rot = train[matches[m].train_index].angle_deg - query[matches[m].query_index].angle_deg;
    if (rot < 0.0f) rot += 360.0f;
    const int bin = std::min(static_cast<int>(rot * (kBins / 360.0f)), kBins - 1);
    hist[bin].push_back(m);
  }
  std::array<int, kBins> order;
  for (int b = 0; b < kBins; ++b) order[b] = b;
  std::stable_sort(order.begin(), order.end(),
                   [&hist](int a, int b) { return hist[a].size() > hist[b].size(); });
  std::vector<char> keep(matches.size(), 0);
  const int n = std::clamp(bins_kept, 0, kBins);
  for (int i = 0; i < n; ++i) {
    // As ORB-SLAM2: a bin far smaller than the largest is not a consistent rotation.
    if (i > 0 && hist[order[i]].size() * 10 < hist[order[0]].size()) break;
    for (const int m : hist[order[i]]) keep[m] = 1;
  }
  std::vector<Match> out;
  for (int m = 0; m < static_cast<int>(matches.size()); ++m) {
    if (keep[m] != 0) out.push_back(matches[m]);
  }
  return out;
}

std::vector<Match> match_features(const OrbFeatures& query, const OrbFeatures& train,
                                  const MatchOptions& options) {
  std::vector<Match> matches = match_descriptors(query.descriptors, train.descriptors, options);
  if (options.check_orientation) {
    matches =
        filter_by_orientation(matches, query.keypoints, train.keypoints, options.rotation_bins);
  }
  return matches;
}

void KeypointGrid::build(std::span<const Keypoint> keypoints, int width, int height,
                         float cell_size_px) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("KeypointGrid: empty image size");
  if (!(cell_size_px > 0.0f)) throw std::invalid_argument("KeypointGrid: cell size <= 0");
  inv_cell_ = 1.0f / cell_size_px;
  cols_ = std::max(1, static_cast<int>(std::ceil(width * inv_cell_)));
  rows_ = std::max(1, static_cast<int>(std::ceil(height * inv_cell_)));
  const int n = static_cast<int>(keypoints.size());
  uv_.resize(n);
  octave_.resize(n);
  std::vector<int> cell(n);
  cell_start_.assign(static_cast<std::size_t>(cols_) * rows_ + 1, 0);
  for (int i = 0; i < n; ++i) {
    uv_[i] = keypoints[i].uv;
    octave_[i] = keypoints[i].octave;
    const int cx = std::clamp(static_cast<int>(std::floor(uv_[i].x() * inv_cell_)), 0, cols_ - 1);
    const int cy = std::clamp(static_cast<int>(std::floor(uv_[i].y() * inv_cell_)), 0, rows_ - 1);
    cell[i] = cy * cols_ + cx;
    ++cell_start_[cell[i] + 1];
  }
  for (std::size_t c = 1; c < cell_start_.size(); ++c) cell_start_[c] += cell_start_[c - 1];
  cell_items_.resize(n);
  std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (int i = 0; i < n; ++i) cell_items_[fill[cell[i]]++] = i;  // ascending within a cell
}

void KeypointGrid::query(const Eigen::Vector2f& center, float radius_px, int min_octave,
                         int max_octave, std::vector<int>* out) const {
  out->clear();
  if (uv_.empty() || !(radius_px >= 0.0f) || !center.allFinite()) return;
  // Keypoints outside the image sit in the border cells, so the cell range is clamped rather
  // than cut: a query near the border still sees them.
  const int cx0 =
      std::clamp(static_cast<int>(std::floor((center.x() - radius_px) * inv_cell_)), 0, cols_ - 1);
  const int cx1 =
      std::clamp(static_cast<int>(std::floor((center.x() + radius_px) * inv_cell_)), 0, cols_ - 1);
  const int cy0 =
      std::clamp(static_cast<int>(std::floor((center.y() - radius_px) * inv_cell_)), 0, rows_ - 1);
  const int cy1 =
      std::clamp(static_cast<int>(std::floor((center.y() + radius_px) * inv_cell_)), 0, rows_ - 1);
  const float r2 = radius_px * radius_px;
  for (int cy = cy0; cy <= cy1; ++cy) {
    for (int cx = cx0; cx <= cx1; ++cx) {
      const int c = cy * cols_ + cx;
      for (int k = cell_start_[c]; k < cell_start_[c + 1]; ++k) {
        const int i = cell_items_[k];
        if (octave_[i] < min_octave || (max_octave >= 0 && octave_[i] > max_octave)) continue;
        if ((uv_[i] - center).squaredNorm() <= r2) out->push_back(i);
      }
    }
  }
  std::sort(out->begin(), out->end());
}

std::vector<int> KeypointGrid::query(const Eigen::Vector2f& center, float radius_px, int min_octave,
                                     int max_octave) const {
  std::vector<int> out;
  query(center, radius_px, min_octave, max_octave, &out);
  return out;
}

std::vector<int> match_by_projection(std::span<const ProjectionQuery> queries,
                                     const OrbFeatures& frame, const KeypointGrid& grid,
                                     const ScalePyramid& pyramid,
                                     const ProjectionMatchOptions& options,
                                     std::vector<int>* distances) {
  if (grid.size() != frame.size() || frame.descriptors.size() != frame.keypoints.size()) {
    throw std::invalid_argument("match_by_projection: grid and frame differ in size");
  }
  std::vector<int> result(queries.size(), -1);
  std::vector<int> dist(queries.size(), kNoDistance);
  std::vector<int> owner(frame.size(), -1);  // query currently holding each keypoint
  std::vector<int> candidates;
  const int top = pyramid.num_levels - 1;
  for (int q = 0; q < static_cast<int>(queries.size()); ++q) {
    const ProjectionQuery& pq = queries[q];
    const int level = std::clamp(pq.predicted_octave, 0, top);
    const float radius = options.radius_px * pyramid.scale_factors[level] * pq.radius_factor;
    grid.query(pq.uv, radius, std::max(level - options.octave_window, 0),
               std::min(level + options.octave_window, top), &candidates);
    int best = kNoDistance;
    int second = kNoDistance;
    int best_index = -1;
    int best_octave = -1;
    int second_octave = -1;
    std::vector<int>& cand_dist = scratch(candidates.size());
    distances_fn()(pq.descriptor, frame.descriptors.data(), candidates.data(),
                   static_cast<int>(candidates.size()), cand_dist.data());
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      const int i = candidates[c];
      const int d = cand_dist[c];
      if (d < best) {
        second = best;
        second_octave = best_octave;
        best = d;
        best_index = i;
        best_octave = frame.keypoints[i].octave;
      } else if (d < second) {
        second = d;
        second_octave = frame.keypoints[i].octave;
      }
    }
    if (best > options.max_distance) continue;
    if (options.ratio < 1.0f && second != kNoDistance && best_octave == second_octave &&
        static_cast<float>(best) >= options.ratio * static_cast<float>(second)) {
      continue;
    }
    const int prev = owner[best_index];
    if (prev >= 0) {
      if (dist[prev] <= best) continue;
      result[prev] = -1;
      dist[prev] = kNoDistance;
    }
    owner[best_index] = q;
    result[q] = best_index;
    dist[q] = best;
  }
  if (distances != nullptr) {
    distances->resize(queries.size());
    for (std::size_t q = 0; q < queries.size(); ++q) {
      (*distances)[q] = result[q] >= 0 ? dist[q] : -1;
    }
  }
  return result;
}

}  // namespace slam::features
