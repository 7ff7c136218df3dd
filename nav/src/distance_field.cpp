#include "nav/distance_field.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace nav {
namespace {

// 1D squared distance transform (Felzenszwalb & Huttenlocher 2012): d[q] = min_p (q - p)^2 + f[p].
void edt_1d(const double* f, int n, double* d, int* v, double* z) {
  const double inf = std::numeric_limits<double>::infinity();
  int k = 0;
  v[0] = 0;
  z[0] = -inf;
  z[1] = inf;
  for (int q = 1; q < n; ++q) {
    auto meet = [&](int p) {
      return ((f[q] + static_cast<double>(q) * q) - (f[p] + static_cast<double>(p) * p)) / (2.0 * (q - p));
    };
    double s = meet(v[k]);
    while (s <= z[k]) {
      --k;
      s = meet(v[k]);
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = inf;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const double dq = q - v[k];
    d[q] = dq * dq + f[v[k]];
  }
}

}  // namespace

void DistanceField::compute(const OccupancyGrid& grid, const Eigen::AlignedBox2i& window,
                            double max_distance_m) {
  origin_ = grid.options().origin_xy_m;
  res_ = grid.resolution();
  max_m_ = max_distance_m;
  x0_ = std::max(window.min().x(), 0);
  y0_ = std::max(window.min().y(), 0);
  const int x1 = std::min(window.max().x(), grid.width() - 1);
  const int y1 = std::min(window.max().y(), grid.height() - 1);
  w_ = std::max(0, x1 - x0_ + 1);
  h_ = std::max(0, y1 - y0_ + 1);
  dist_.assign(static_cast<std::size_t>(w_) * static_cast<std::size_t>(h_), static_cast<float>(max_m_));
  if (w_ == 0 || h_ == 0) return;
  // "Infinity" large enough to exceed any in-window squared distance, small enough for floats.
  const double big = 4.0 * static_cast<double>(w_ + h_) * static_cast<double>(w_ + h_) + 1.0;
  std::vector<double> g(dist_.size());
  bool any = false;
  for (int y = 0; y < h_; ++y) {
    for (int x = 0; x < w_; ++x) {
      const bool occ = grid.occupied({x0_ + x, y0_ + y});
      any = any || occ;
      g[static_cast<std::size_t>(y) * w_ + x] = occ ? 0.0 : big;
    }
  }
  if (!any) return;  // all max_distance
  const int n = std::max(w_, h_);
  std::vector<double> f(n), d(n), z(n + 1);
  std::vector<int> v(n);
  for (int x = 0; x < w_; ++x) {  // columns
    for (int y = 0; y < h_; ++y) f[y] = g[static_cast<std::size_t>(y) * w_ + x];
    edt_1d(f.data(), h_, d.data(), v.data(), z.data());
    for (int y = 0; y < h_; ++y) g[static_cast<std::size_t>(y) * w_ + x] = d[y];
  }
  const float cap = static_cast<float>(max_m_);
  for (int y = 0; y < h_; ++y) {  // rows
    double* row = g.data() + static_cast<std::size_t>(y) * w_;
    edt_1d(row, w_, d.data(), v.data(), z.data());
    for (int x = 0; x < w_; ++x) {
      dist_[static_cast<std::size_t>(y) * w_ + x] =
          std::min(cap, static_cast<float>(std::sqrt(d[x]) * res_));
    }
  }
}

double DistanceField::at(const Eigen::Vector2d& xy) const {
  const Eigen::Vector2d q = (xy - origin_) / res_;
  if (!std::isfinite(q.x()) || !std::isfinite(q.y())) return 0.0;
  const double bx = std::clamp(std::floor(q.x()), -1e8, 1e8), by = std::clamp(std::floor(q.y()), -1e8, 1e8);
  return at(Cell{static_cast<int>(bx), static_cast<int>(by)});
}

Eigen::AlignedBox2i DistanceField::window() const {
  if (w_ == 0 || h_ == 0) return Eigen::AlignedBox2i();
  return Eigen::AlignedBox2i(Eigen::Vector2i(x0_, y0_), Eigen::Vector2i(x0_ + w_ - 1, y0_ + h_ - 1));
}

}  // namespace nav
