#include "slam/io/tum.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <string>
#include <tuple>

namespace slam::io {
namespace {

struct NamedIntrinsics {
  std::array<std::string_view, 2> names;
  api::CameraIntrinsics intrinsics;
};

// From the TUM RGB-D benchmark's "File Formats" page (color camera, 640 x 480).
const std::array<NamedIntrinsics, 4>& published() {
  static const std::array<NamedIntrinsics, 4> table = {{
      {{"freiburg1", "fr1"},
       {640, 480, 517.3, 516.5, 318.6, 255.3, {0.2624, -0.9531, -0.0054, 0.0026, 1.1633}}},
      {{"freiburg2", "fr2"},
       {640, 480, 520.9, 521.0, 325.1, 249.7, {0.2312, -0.7849, -0.0033, -0.0001, 0.9172}}},
      {{"freiburg3", "fr3"}, {640, 480, 535.4, 539.2, 320.1, 247.6, {0.0, 0.0, 0.0, 0.0, 0.0}}},
      {{"ros_default", "ros_default"}, {640, 480, 525.0, 525.0, 319.5, 239.5, {}}},
  }};
  return table;
}

}  // namespace

api::CameraIntrinsics tum_intrinsics(std::string_view name) {
  for (const auto& entry : published()) {
    if (entry.names[0] == name || entry.names[1] == name) return entry.intrinsics;
  }
  throw DatasetError("unknown TUM camera '" + std::string(name) +
                     "'; known: freiburg1 (fr1), freiburg2 (fr2), freiburg3 (fr3), ros_default");
}

std::optional<std::string_view> tum_camera_from_folder(const std::filesystem::path& folder) {
  std::filesystem::path p = folder.lexically_normal();
  if (p.filename().empty()) p = p.parent_path();  // "dir/" names "dir"
  const std::string name = p.filename().string();
  for (const auto& entry : published()) {
    if (entry.names[0].starts_with("freiburg") && name.find(entry.names[0]) != std::string::npos) {
      return entry.names[0];
    }
  }
  return std::nullopt;
}

namespace {

std::int64_t to_ns(double seconds) {
  if (!(seconds > 0.0) || !std::isfinite(seconds)) {
    throw DatasetError("association window must be > 0 s, got " + std::to_string(seconds));
  }
  return std::llround(seconds * 1e9);
}

// associate.py on stamps given by value; returns index pairs sorted by first stamp.
template <class TimeOf1, class TimeOf2>
std::vector<std::pair<std::size_t, std::size_t>> greedy_associate(std::size_t n1, TimeOf1 t1,
                                                                  std::size_t n2, TimeOf2 t2,
                                                                  std::int64_t max_ns) {
  // Sorted views so that the candidate pairs of each stamp lie in a window.
  std::vector<std::size_t> order2(n2);
  std::iota(order2.begin(), order2.end(), 0);
  std::sort(order2.begin(), order2.end(),
            [&](std::size_t a, std::size_t b) { return t2(a) < t2(b); });
  struct Candidate {
    std::int64_t diff, a, b;
    std::size_t i, j;
  };
  std::vector<Candidate> candidates;
  for (std::size_t i = 0; i < n1; ++i) {
    const std::int64_t a = t1(i).ns();
    auto lo = std::lower_bound(order2.begin(), order2.end(), a - max_ns,
                               [&](std::size_t j, std::int64_t v) { return t2(j).ns() <= v; });
    for (auto it = lo; it != order2.end() && t2(*it).ns() - a < max_ns; ++it) {
      const std::int64_t b = t2(*it).ns();
      candidates.push_back({std::abs(a - b), a, b, i, *it});
    }
  }
  // Python sorts the tuples (diff, a, b); the indices only break ties between repeated stamps.
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& x, const Candidate& y) {
    return std::tie(x.diff, x.a, x.b, x.i, x.j) < std::tie(y.diff, y.a, y.b, y.i, y.j);
  });
  std::vector<bool> used1(n1, false), used2(n2, false);
  std::vector<std::pair<std::size_t, std::size_t>> matches;
  for (const auto& c : candidates) {
    if (used1[c.i] || used2[c.j]) continue;
    used1[c.i] = used2[c.j] = true;
    matches.emplace_back(c.i, c.j);
  }
  std::sort(matches.begin(), matches.end(), [&](const auto& x, const auto& y) {
    return std::make_pair(t1(x.first), t2(x.second)) < std::make_pair(t1(y.first), t2(y.second));
  });
  return matches;
}

}  // namespace

std::vector<std::pair<std::size_t, std::size_t>> associate(const std::vector<api::Time>& first,
                                                           const std::vector<api::Time>& second,
                                                           double max_difference_s) {
  return greedy_associate(
      first.size(), [&](std::size_t i) { return first[i]; }, second.size(),
      [&](std::size_t j) { return second[j]; }, to_ns(max_difference_s));
}

AssociatedImageReader::AssociatedImageReader(ImageListReader color, ImageListReader depth,
                                             double max_difference_s)
    : color_(std::move(color)),
      depth_(std::move(depth)),
      max_difference_ns_(to_ns(max_difference_s)) {
  next_color_ = color_.next();
  next_depth_ = depth_.next();
}

std::optional<AssociatedImages> AssociatedImageReader::next() {
  while (ready_.empty() && (next_color_ || next_depth_)) read_block();
  if (ready_.empty()) return std::nullopt;
  AssociatedImages out = std::move(ready_.front());
  ready_.pop_front();
  return out;
}

// Reads, in merged stamp order, until the buffered stamps cannot pair with any later one: the next
// depth stamp is at least max_difference after the last buffered color stamp and vice versa (the
// streams never go back in time). No candidate pair crosses such a cut, so the greedy matching of
// the block is the greedy matching of the whole lists restricted to it.
void AssociatedImageReader::read_block() {
  std::vector<ImageEntry> color, depth;
  const auto closed = [&] {
    const bool color_done = color.empty() || !next_depth_ ||
                            next_depth_->t.ns() - color.back().t.ns() >= max_difference_ns_;
    const bool depth_done = depth.empty() || !next_color_ ||
                            next_color_->t.ns() - depth.back().t.ns() >= max_difference_ns_;
    return color_done && depth_done;
  };
  do {
    if (next_color_ && (!next_depth_ || next_color_->t <= next_depth_->t)) {
      color.push_back(std::move(*next_color_));
      next_color_ = color_.next();
    } else {
      depth.push_back(std::move(*next_depth_));
      next_depth_ = depth_.next();
    }
  } while (!closed());
  const auto matches = greedy_associate(
      color.size(), [&](std::size_t i) { return color[i].t; }, depth.size(),
      [&](std::size_t j) { return depth[j].t; }, max_difference_ns_);
  for (const auto& [i, j] : matches) ready_.push_back({std::move(color[i]), std::move(depth[j])});
  unmatched_color_ += color.size() - matches.size();
  unmatched_depth_ += depth.size() - matches.size();
}

}  // namespace slam::io
