#include "slam/planes/plane_extractor.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <limits>
#include <numeric>
#include <queue>
#include <stdexcept>

#include "plane_fit.hpp"
#include "slam/geometry/camera.hpp"

namespace slam::planes {

const char* to_string(PlaneExtractionStatus status) {
  switch (status) {
    case PlaneExtractionStatus::kOk: return "ok";
    case PlaneExtractionStatus::kEmptyDepth: return "empty depth";
    case PlaneExtractionStatus::kBadFormat: return "bad depth format";
    case PlaneExtractionStatus::kSizeMismatch: return "depth size differs from the intrinsics";
    case PlaneExtractionStatus::kNoValidDepth: return "no valid depth";
  }
  return "unknown";
}

namespace {

using internal::Moments;

// Smallest eigenvalue of the points' covariance = mean squared distance to the best plane.
double fit_mse(const Moments& m) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(m.covariance(), Eigen::EigenvaluesOnly);
  return std::max(es.eigenvalues()(0), 0.0);
}

// MSE and normal (toward the origin) of the best plane, from one eigen decomposition.
double fit_plane_mse(const Moments& m, Eigen::Vector3d* normal) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(m.covariance(), Eigen::ComputeEigenvectors);
  Eigen::Vector3d n = es.eigenvectors().col(0).normalized();
  if (n.dot(m.centroid()) > 0.0) n = -n;
  *normal = n;
  return std::max(es.eigenvalues()(0), 0.0);
}

// Mean squared distance of the points to the plane through their centroid with normal n: the
// Rayleigh quotient n^T C n, an upper bound of the MSE of the best plane and equal to it when n
// is the best plane's normal. sum (n.p)^2 / N - (n.c)^2, no eigen decomposition: the cheap
// ranking of merge candidates.
double mse_along(const Moments& m, const Eigen::Vector3d& n) {
  const double nx = n.x(), ny = n.y(), nz = n.z();
  const double q = nx * nx * m.sxx + ny * ny * m.syy + nz * nz * m.szz +
                   2.0 * (nx * ny * m.sxy + nx * nz * m.sxz + ny * nz * m.syz);
  const double l = (nx * m.sx + ny * m.sy + nz * m.sz) / m.n;
  return std::max(q / m.n - l * l, 0.0);
}

struct HeapEntry {
  double mse;
  int node;
  int version;
  bool operator>(const HeapEntry& o) const {
    return mse > o.mse || (mse == o.mse && node > o.node);
  }
};

struct Node {
  Moments m;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double mse = 0.0;
  int version = 0;
  bool alive = false;
  std::vector<int> nbrs;
  std::vector<int> blocks;
};

}  // namespace

struct PlaneExtractor::Impl {
  PlaneExtractionOptions opt;
  api::CameraIntrinsics K;
  int W = 0, H = 0;   // full resolution
  int s = 1;          // downsample
  int w = 0, h = 0;   // processing resolution
  int B = 8;          // block side (processing px)
  int bw = 0, bh = 0; // block grid (ceil)
  double pixel_angle = 0.0;
  std::vector<float> rx, ry;   // ray x/z, y/z per processing pixel
  std::vector<float> X, Y, Z;  // organized cloud; Z == 0: missing
  std::vector<Node> nodes;     // one per block, merged in place
  std::vector<int> stamp;
  int stamp_counter = 0;
  std::vector<int> block_segment;
  std::vector<std::int16_t> label;
  std::vector<float> best_dist;

  double sigma(double z) const { return opt.noise.sigma_m(z); }
  double mse_max(const Moments& m) const {
    const double r = opt.merge_sigma_factor * std::sqrt(m.s_sigma2 / m.n) + opt.merge_margin_m;
    return r * r;
  }
  double discontinuity(double z) const {
    return opt.discontinuity_factor * z * pixel_angle + 4.242640687119285 * sigma(z) +
           opt.discontinuity_min_m;
  }
  double refine_threshold(double z) const {
    return opt.refine_sigma_factor * sigma(z) + opt.merge_margin_m;
  }

  bool load_depth(const api::Image& depth, PlaneExtractionResult* out);
  void init_blocks(PlaneExtractionResult* out);
  std::vector<int> cluster();
  void remove_edge(int from, int to);
  void merge_into(int v, int u);
  void refine(const std::vector<int>& segments, PlaneExtractionResult* out);
  void finish_without_refine(const std::vector<int>& segments, PlaneExtractionResult* out);
  void emit(std::vector<Moments> moments, PlaneExtractionResult* out);
};

PlaneExtractor::PlaneExtractor(const PlaneExtractionOptions& options,
                               const api::CameraIntrinsics& intrinsics)
    : impl_(std::make_unique<Impl>()) {
  const auto& o = options;
  if (o.downsample != 1 && o.downsample != 2)
    throw std::invalid_argument("PlaneExtractionOptions: downsample must be 1 or 2");
  if (o.block_size_px < 2)
    throw std::invalid_argument("PlaneExtractionOptions: block_size_px must be >= 2");
  if (!(o.min_depth_m > 0.0) || !(o.max_depth_m > o.min_depth_m))
    throw std::invalid_argument("PlaneExtractionOptions: need 0 < min_depth_m < max_depth_m");
  if (o.max_missing_fraction < 0.0 || o.max_missing_fraction >= 1.0 ||
      o.discontinuity_factor < 0.0 || o.discontinuity_min_m < 0.0 ||
      !(o.merge_sigma_factor > 0.0) || o.merge_margin_m < 0.0 || !(o.refine_sigma_factor > 0.0) ||
      !(o.max_merge_angle_rad > 0.0) || !(o.max_block_residual_sigma > 0.0) ||
      !(o.coplanar_max_angle_rad >= 0.0) || !(o.coplanar_sigma_factor >= 0.0) ||
      o.min_plane_pixels < 0 || o.noise.base_m < 0.0 || o.noise.quadratic_per_m < 0.0)
    throw std::invalid_argument("PlaneExtractionOptions: a factor or threshold is out of range");
  const geometry::PinholeCamera camera(intrinsics);  // throws for bad intrinsics
  Impl& m = *impl_;
  m.opt = o;
  m.K = intrinsics;
  m.W = intrinsics.width;
  m.H = intrinsics.height;
  m.s = o.downsample;
  m.w = m.W / m.s;
  m.h = m.H / m.s;
  m.B = o.block_size_px;
  m.bw = (m.w + m.B - 1) / m.B;
  m.bh = (m.h + m.B - 1) / m.B;
  m.pixel_angle = m.s / std::max(intrinsics.fx, intrinsics.fy);
  m.rx.resize(static_cast<std::size_t>(m.w) * m.h);
  m.ry.resize(m.rx.size());
  for (int v = 0; v < m.h; ++v) {
    for (int u = 0; u < m.w; ++u) {
      const Eigen::Vector2d uv(u * m.s, v * m.s);
      Eigen::Vector2d xn((uv.x() - intrinsics.cx) / intrinsics.fx,
                         (uv.y() - intrinsics.cy) / intrinsics.fy);
      if (camera.has_distortion()) xn = camera.undistort(xn);
      m.rx[v * m.w + u] = static_cast<float>(xn.x());
      m.ry[v * m.w + u] = static_cast<float>(xn.y());
    }
  }
  m.X.resize(m.rx.size());
  m.Y.resize(m.rx.size());
  m.Z.resize(m.rx.size());
  m.label.resize(m.rx.size());
  m.best_dist.resize(m.rx.size());
  m.nodes.resize(static_cast<std::size_t>(m.bw) * m.bh);
  m.stamp.assign(m.nodes.size(), 0);
  m.block_segment.resize(m.nodes.size());
}

PlaneExtractor::~PlaneExtractor() = default;
PlaneExtractor::PlaneExtractor(PlaneExtractor&&) noexcept = default;
PlaneExtractor& PlaneExtractor::operator=(PlaneExtractor&&) noexcept = default;

const PlaneExtractionOptions& PlaneExtractor::options() const { return impl_->opt; }

bool PlaneExtractor::Impl::load_depth(const api::Image& depth, PlaneExtractionResult* out) {
  auto fail = [&](PlaneExtractionStatus st, std::string msg) {
    out->status = st;
    out->message = std::move(msg);
    return false;
  };
  if (depth.empty()) return fail(PlaneExtractionStatus::kEmptyDepth, "depth image is empty");
  if (depth.format != api::PixelFormat::kDepthU16 && depth.format != api::PixelFormat::kDepthF32)
    return fail(PlaneExtractionStatus::kBadFormat, "depth image is not kDepthU16 or kDepthF32");
  if (depth.width != W || depth.height != H)
    return fail(PlaneExtractionStatus::kSizeMismatch,
                "depth image is " + std::to_string(depth.width) + "x" +
                    std::to_string(depth.height) + ", intrinsics say " + std::to_string(W) + "x" +
                    std::to_string(H));
  const std::size_t bpp = static_cast<std::size_t>(api::bytes_per_pixel(depth.format));
  const std::size_t step = depth.step == 0 ? bpp * static_cast<std::size_t>(W) : depth.step;
  if (step < bpp * static_cast<std::size_t>(W) ||
      depth.data->size() < step * static_cast<std::size_t>(H - 1) + bpp * W)
    return fail(PlaneExtractionStatus::kBadFormat, "depth buffer is smaller than its size says");
  const bool u16 = depth.format == api::PixelFormat::kDepthU16;
  if (u16 && !(depth.depth_scale > 0.0))
    return fail(PlaneExtractionStatus::kBadFormat, "depth_scale must be > 0");
  const float inv_scale = u16 ? static_cast<float>(1.0 / depth.depth_scale) : 1.0f;
  const float zmin = static_cast<float>(opt.min_depth_m);
  const float zmax = static_cast<float>(opt.max_depth_m);
  const std::uint8_t* base = depth.data->data();
  int valid = 0;
  for (int v = 0; v < h; ++v) {
    const std::uint8_t* row = base + step * static_cast<std::size_t>(v * s);
    for (int u = 0; u < w; ++u) {
      float z;
      if (u16) {
        std::uint16_t raw;
        std::memcpy(&raw, row + 2 * static_cast<std::size_t>(u * s), 2);
        z = raw * inv_scale;
      } else {
        std::memcpy(&z, row + 4 * static_cast<std::size_t>(u * s), 4);
      }
      const int i = v * w + u;
      if (!(z >= zmin && z <= zmax)) z = 0.0f;  // also NaN
      Z[i] = z;
      X[i] = z * rx[i];
      Y[i] = z * ry[i];
      valid += z > 0.0f;
    }
  }
  if (valid == 0)
    return fail(PlaneExtractionStatus::kNoValidDepth, "no pixel has depth within range");
  return true;
}

void PlaneExtractor::Impl::init_blocks(PlaneExtractionResult* out) {
  const int max_missing = static_cast<int>(opt.max_missing_fraction * B * B);
  int valid_blocks = 0;
  for (int by = 0; by < bh; ++by) {
    for (int bx = 0; bx < bw; ++bx) {
      const int b = by * bw + bx;
      Node& node = nodes[b];
      node.alive = false;
      node.version = 0;
      node.nbrs.clear();
      node.blocks.clear();
      node.m = Moments{};
      const int x0 = bx * B, y0 = by * B;
      if (x0 + B > w || y0 + B > h) continue;  // partial block at the border
      int missing = 0;
      bool broken = false;
      Moments m;
      for (int v = y0; v < y0 + B && !broken; ++v) {
        for (int u = x0; u < x0 + B; ++u) {
          const int i = v * w + u;
          const float z = Z[i];
          if (z == 0.0f) {
            if (++missing > max_missing) {
              broken = true;
              break;
            }
            continue;
          }
          const double sg = sigma(z);
          m.add(X[i], Y[i], z, sg * sg);
          const double thr = discontinuity(z);
          if (u + 1 < x0 + B && Z[i + 1] != 0.0f && std::abs(Z[i + 1] - z) > thr) broken = true;
          if (v + 1 < y0 + B && Z[i + w] != 0.0f && std::abs(Z[i + w] - z) > thr) broken = true;
          if (broken) break;
        }
      }
      if (broken || m.n < 3.0) continue;
      Eigen::Vector3d n;
      const double mse = fit_plane_mse(m, &n);
      if (mse > mse_max(m)) continue;
      const double d = -n.dot(m.centroid());
      for (int v = y0; v < y0 + B && !broken; ++v) {
        for (int u = x0; u < x0 + B; ++u) {
          const int i = v * w + u;
          const float z = Z[i];
          if (z == 0.0f) continue;
          const double r = std::abs(n.x() * X[i] + n.y() * Y[i] + n.z() * z + d);
          if (r > opt.max_block_residual_sigma * sigma(z) + opt.merge_margin_m) {
            broken = true;
            break;
          }
        }
      }
      if (broken) continue;
      node.m = m;
      node.mse = mse;
      node.normal = n;
      node.alive = true;
      node.blocks.push_back(b);
      ++valid_blocks;
    }
  }
  const double cos_max = std::cos(opt.max_merge_angle_rad);
  for (int by = 0; by < bh; ++by) {
    for (int bx = 0; bx < bw; ++bx) {
      const int b = by * bw + bx;
      if (!nodes[b].alive) continue;
      auto link = [&](int c) {
        if (!nodes[c].alive) return;
        if (nodes[b].normal.dot(nodes[c].normal) < cos_max) return;
        nodes[b].nbrs.push_back(c);
        nodes[c].nbrs.push_back(b);
      };
      if (bx + 1 < bw) link(b + 1);
      if (by + 1 < bh) link(b + bw);
    }
  }
  out->valid_blocks = valid_blocks;
  out->total_blocks = bw * bh;
}

void PlaneExtractor::Impl::remove_edge(int from, int to) {
  auto& l = nodes[from].nbrs;
  auto it = std::find(l.begin(), l.end(), to);
  if (it != l.end()) {
    *it = l.back();
    l.pop_back();
  }
}

// Merges node u into node v (v keeps its id; u dies).
void PlaneExtractor::Impl::merge_into(int v, int u) {
  Node& nv = nodes[v];
  Node& nu = nodes[u];
  nv.m += nu.m;
  nv.blocks.insert(nv.blocks.end(), nu.blocks.begin(), nu.blocks.end());
  ++stamp_counter;
  stamp[v] = stamp_counter;
  stamp[u] = stamp_counter;
  std::vector<int> merged;
  merged.reserve(nv.nbrs.size() + nu.nbrs.size());
  for (int x : nv.nbrs) {
    if (stamp[x] == stamp_counter) continue;
    stamp[x] = stamp_counter;
    merged.push_back(x);
  }
  for (int x : nu.nbrs) {
    if (x == v) continue;
    // x loses its edge to u; it gains one to v unless it had it.
    auto& l = nodes[x].nbrs;
    auto it = std::find(l.begin(), l.end(), u);
    const bool had_v = stamp[x] == stamp_counter;
    if (it != l.end()) {
      if (had_v) {
        *it = l.back();
        l.pop_back();
      } else {
        *it = v;
      }
    }
    if (!had_v) {
      stamp[x] = stamp_counter;
      merged.push_back(x);
    }
  }
  nv.nbrs = std::move(merged);
  nu.alive = false;
  nu.nbrs.clear();
  nu.blocks.clear();
  nv.mse = fit_plane_mse(nv.m, &nv.normal);
  ++nv.version;
}

std::vector<int> PlaneExtractor::Impl::cluster() {
  std::priority_queue<HeapEntry, std::vector<HeapEntry>, std::greater<>> heap;
  for (int b = 0; b < static_cast<int>(nodes.size()); ++b)
    if (nodes[b].alive) heap.push({nodes[b].mse, b, nodes[b].version});
  const double cos_max = std::cos(opt.max_merge_angle_rad);
  const double min_points = static_cast<double>(opt.min_plane_pixels) / (s * s);
  std::vector<int> segments;
  while (!heap.empty()) {
    const HeapEntry e = heap.top();
    heap.pop();
    Node& nv = nodes[e.node];
    if (!nv.alive || nv.version != e.version) continue;
    // The neighbour giving the lowest merged MSE, ranked by the Rayleigh quotient along the
    // larger node's normal (exact for a block joining a large plane, and ~20 flops instead of
    // an eigen decomposition); the winner's merged MSE is then computed exactly.
    int best = -1;
    double best_rank = std::numeric_limits<double>::infinity();
    Moments best_m;
    for (int x : nv.nbrs) {
      const Node& nx = nodes[x];
      if (nv.normal.dot(nx.normal) < cos_max) continue;
      const Moments mm = nv.m + nx.m;
      const double rank = mse_along(mm, nv.m.n >= nx.m.n ? nv.normal : nx.normal);
      if (rank < best_rank) {
        best_rank = rank;
        best = x;
        best_m = mm;
      }
    }
    const double best_mse = best >= 0 ? fit_mse(best_m) : 0.0;
    if (best < 0 || best_mse > mse_max(best_m)) {
      // v cannot grow: it leaves the graph, as a plane when it is large enough.
      for (int x : nv.nbrs) remove_edge(x, e.node);
      nv.nbrs.clear();
      nv.alive = false;
      if (nv.m.n >= min_points) segments.push_back(e.node);
      continue;
    }
    merge_into(e.node, best);
    heap.push({nv.mse, e.node, nv.version});
  }
  return segments;
}

void PlaneExtractor::Impl::emit(std::vector<Moments> moments, PlaneExtractionResult* out) {
  // moments[k] belongs to internal label k + 1 (label[] values).
  const int K = static_cast<int>(moments.size());
  const double min_points = static_cast<double>(opt.min_plane_pixels) / (s * s);
  std::vector<Plane> planes(K);
  std::vector<bool> ok(K, false);
  auto fit = [&](int k) {
    ok[k] = moments[k].n >= 3.0 &&
            internal::plane_from_moments(moments[k], moments[k].s_sigma2 / moments[k].n,
                                         Eigen::Vector3d::Zero(), &planes[k]);
  };
  for (int k = 0; k < K; ++k) fit(k);
  // Union of coplanar planes: root[k] is the plane k was merged into.
  std::vector<int> root(K);
  std::iota(root.begin(), root.end(), 0);
  if (opt.merge_coplanar) {
    const double cos_max = std::cos(opt.coplanar_max_angle_rad);
    bool changed = true;
    while (changed) {
      changed = false;
      for (int i = 0; i < K && !changed; ++i) {
        if (root[i] != i || !ok[i]) continue;
        for (int j = i + 1; j < K; ++j) {
          if (root[j] != j || !ok[j]) continue;
          if (planes[i].normal.dot(planes[j].normal) < cos_max) continue;
          const double sg_i = std::sqrt(moments[i].s_sigma2 / moments[i].n);
          const double sg_j = std::sqrt(moments[j].s_sigma2 / moments[j].n);
          if (std::abs(planes[i].signed_distance(planes[j].centroid_m)) >
                  opt.coplanar_sigma_factor * sg_j + opt.merge_margin_m ||
              std::abs(planes[j].signed_distance(planes[i].centroid_m)) >
                  opt.coplanar_sigma_factor * sg_i + opt.merge_margin_m)
            continue;
          const Moments merged = moments[i] + moments[j];
          if (fit_mse(merged) > mse_max(merged)) continue;
          moments[i] = merged;
          root[j] = i;
          ok[j] = false;
          fit(i);
          changed = true;
        }
      }
    }
  }
  auto find = [&](int k) {
    while (root[k] != k) k = root[k];
    return k;
  };
  std::vector<int> order;
  for (int k = 0; k < K; ++k)
    if (root[k] == k && ok[k] && moments[k].n >= min_points) order.push_back(k);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return moments[a].n > moments[b].n; });
  std::vector<std::uint8_t> final_label(K, 0);
  out->planes.reserve(order.size());
  for (int k : order) {
    Plane p = planes[k];
    p.label = static_cast<int>(out->planes.size()) + 1;
    if (p.label <= 254) final_label[k] = static_cast<std::uint8_t>(p.label);
    out->planes.push_back(p);
  }
  if (!opt.output_labels) return;
  std::vector<std::uint8_t> remap(K + 1, 0);
  for (int k = 0; k < K; ++k) remap[k + 1] = final_label[find(k)];
  auto buf = std::make_shared<std::vector<std::uint8_t>>(static_cast<std::size_t>(w) * h);
  for (std::size_t i = 0; i < buf->size(); ++i)
    (*buf)[i] = label[i] > 0 ? remap[label[i]] : 0;
  out->labels.width = w;
  out->labels.height = h;
  out->labels.format = api::PixelFormat::kMono8;
  out->labels.step = static_cast<std::size_t>(w);
  out->labels.data = std::move(buf);
  out->label_downsample = s;
}

void PlaneExtractor::Impl::finish_without_refine(const std::vector<int>& segments,
                                                 PlaneExtractionResult* out) {
  std::fill(label.begin(), label.end(), 0);
  std::vector<Moments> moments;
  for (int seg : segments) {
    moments.push_back(nodes[seg].m);
    const auto lab = static_cast<std::int16_t>(moments.size());
    for (int b : nodes[seg].blocks) {
      const int x0 = (b % bw) * B, y0 = (b / bw) * B;
      for (int v = y0; v < y0 + B; ++v)
        for (int u = x0; u < x0 + B; ++u) label[v * w + u] = lab;
    }
  }
  emit(std::move(moments), out);
}

void PlaneExtractor::Impl::refine(const std::vector<int>& segments, PlaneExtractionResult* out) {
  std::fill(label.begin(), label.end(), 0);
  std::fill(best_dist.begin(), best_dist.end(), std::numeric_limits<float>::infinity());
  std::fill(block_segment.begin(), block_segment.end(), -1);
  const int K = static_cast<int>(std::min<std::size_t>(segments.size(), 32000));
  std::vector<Eigen::Vector3d> n(K);
  std::vector<double> d(K);
  std::vector<Moments> moments(K);
  std::deque<int> queue;
  for (int k = 0; k < K; ++k) {
    const Node& node = nodes[segments[k]];
    n[k] = node.normal;
    d[k] = -n[k].dot(node.m.centroid());
    for (int b : node.blocks) block_segment[b] = k;
  }
  // Block pixels: keep those that fit their plane.
  for (int k = 0; k < K; ++k) {
    const auto lab = static_cast<std::int16_t>(k + 1);
    for (int b : nodes[segments[k]].blocks) {
      const int bx = b % bw, by = b / bw;
      const int x0 = bx * B, y0 = by * B;
      for (int v = y0; v < y0 + B; ++v) {
        for (int u = x0; u < x0 + B; ++u) {
          const int i = v * w + u;
          const float z = Z[i];
          if (z == 0.0f) continue;
          const double dist = std::abs(n[k].x() * X[i] + n[k].y() * Y[i] + n[k].z() * z + d[k]);
          if (dist > refine_threshold(z)) continue;
          label[i] = lab;
          best_dist[i] = -1.0f;  // fixed
          const double sg = sigma(z);
          moments[k].add(X[i], Y[i], z, sg * sg);
          const bool border = u == x0 || v == y0 || u == x0 + B - 1 || v == y0 + B - 1;
          if (border) queue.push_back(i);
        }
      }
    }
  }
  // Grow into the pixels of free blocks (no segment) next to the plane's blocks, 4-connected,
  // without crossing a depth step; a pixel reachable from two planes goes to the nearer one.
  auto near_segment = [&](int bq, int k) {
    const int bx = bq % bw, by = bq / bw;
    for (int yy = std::max(by - 1, 0); yy <= std::min(by + 1, bh - 1); ++yy)
      for (int xx = std::max(bx - 1, 0); xx <= std::min(bx + 1, bw - 1); ++xx)
        if (block_segment[yy * bw + xx] == k) return true;
    return false;
  };
  while (!queue.empty()) {
    const int p = queue.front();
    queue.pop_front();
    const int k = label[p] - 1;
    if (k < 0) continue;
    const int pu = p % w, pv = p / w;
    const float zp = Z[p];
    const double thr_step = discontinuity(zp);
    const int nbr[4] = {pu > 0 ? p - 1 : -1, pu + 1 < w ? p + 1 : -1, pv > 0 ? p - w : -1,
                        pv + 1 < h ? p + w : -1};
    for (int q : nbr) {
      if (q < 0) continue;
      const float zq = Z[q];
      if (zq == 0.0f || best_dist[q] < 0.0f || label[q] == k + 1) continue;
      const int bq = ((q / w) / B) * bw + (q % w) / B;
      if (block_segment[bq] >= 0 || !near_segment(bq, k)) continue;
      if (std::abs(zq - zp) > thr_step) continue;
      const double dist = std::abs(n[k].x() * X[q] + n[k].y() * Y[q] + n[k].z() * zq + d[k]);
      if (dist > refine_threshold(zq) || dist >= best_dist[q]) continue;
      label[q] = static_cast<std::int16_t>(k + 1);
      best_dist[q] = static_cast<float>(dist);
      queue.push_back(q);
    }
  }
  for (int i = 0; i < w * h; ++i) {
    if (label[i] > 0 && best_dist[i] >= 0.0f) {
      const double sg = sigma(Z[i]);
      moments[label[i] - 1].add(X[i], Y[i], Z[i], sg * sg);
    }
  }
  emit(std::move(moments), out);
}

PlaneExtractionResult PlaneExtractor::extract(const api::Image& depth) {
  PlaneExtractionResult out;
  Impl& m = *impl_;
  if (!m.load_depth(depth, &out)) return out;
  m.init_blocks(&out);
  const std::vector<int> segments = m.cluster();
  if (m.opt.refine)
    m.refine(segments, &out);
  else
    m.finish_without_refine(segments, &out);
  return out;
}

}  // namespace slam::planes
