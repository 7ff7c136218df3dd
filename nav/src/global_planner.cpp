#include "nav/global_planner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>

namespace nav {

double path_length(std::span<const Eigen::Vector2d> path) {
  double len = 0.0;
  for (std::size_t i = 1; i < path.size(); ++i) len += (path[i] - path[i - 1]).norm();
  return len;
}

std::vector<Eigen::Vector2d> resample_path(std::span<const Eigen::Vector2d> path, double spacing_m) {
  std::vector<Eigen::Vector2d> out;
  if (path.empty()) return out;
  out.push_back(path.front());
  if (path.size() == 1 || !(spacing_m > 0.0)) return {path.begin(), path.end()};
  double carry = 0.0;  // distance along the path since the last output point
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Eigen::Vector2d a = path[i - 1], b = path[i];
    const double seg = (b - a).norm();
    double s = spacing_m - carry;
    while (s < seg) {
      out.push_back(a + (b - a) * (s / seg));
      s += spacing_m;
    }
    carry = seg - (s - spacing_m);
  }
  if ((out.back() - path.back()).norm() > 1e-9) {
    if ((out.back() - path.back()).norm() < 0.3 * spacing_m && out.size() > 1) out.back() = path.back();
    else out.push_back(path.back());
  }
  return out;
}

PathProjection project_on_path(std::span<const Eigen::Vector2d> path, const Eigen::Vector2d& p,
                               std::size_t first, std::size_t last) {
  PathProjection best;
  best.distance_m = std::numeric_limits<double>::infinity();
  if (path.empty()) return best;
  if (path.size() == 1) {
    best.distance_m = (p - path[0]).norm();
    return best;
  }
  last = std::min(last, path.size() - 1);
  first = std::min(first, last > 0 ? last - 1 : 0);
  double arc = 0.0;
  for (std::size_t i = 0; i < first; ++i) arc += (path[i + 1] - path[i]).norm();
  for (std::size_t i = first; i < last; ++i) {
    const Eigen::Vector2d a = path[i], ab = path[i + 1] - path[i];
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double d = (p - (a + t * ab)).norm();
    if (d < best.distance_m) {
      best = {i, t, d, arc + t * std::sqrt(len2)};
    }
    arc += std::sqrt(len2);
  }
  return best;
}

namespace {

struct Node {
  double f;
  int index;
  bool operator>(const Node& o) const { return f > o.f; }
};

}  // namespace

PlanResult GlobalPlanner::plan(const OccupancyGrid& grid, const Eigen::Vector2d& start,
                               const Eigen::Vector2d& goal, std::span<const SoftDisc> soft) const {
  PlanResult r;
  if (!start.allFinite() || !goal.allFinite()) {
    r.reason = "non-finite start or goal";
    return r;
  }
  if (!grid.contains(start)) {
    r.reason = "start is outside the map";
    return r;
  }
  if (!grid.contains(goal)) {
    r.reason = "goal is outside the map";
    return r;
  }
  const double margin = options_.window_margin_m / grid.resolution();
  const Cell s = grid.cell_of(start), g = grid.cell_of(goal);
  Eigen::AlignedBox2i window(Eigen::Vector2i(std::min(s.x, g.x), std::min(s.y, g.y)),
                             Eigen::Vector2i(std::max(s.x, g.x), std::max(s.y, g.y)));
  const int m = static_cast<int>(std::ceil(margin));
  window.min() -= Eigen::Vector2i(m, m);
  window.max() += Eigen::Vector2i(m, m);
  r = plan_in(grid, window, start, goal, soft);
  if (r.found || r.reason.rfind("goal", 0) == 0) return r;
  // Nothing in the window: search everything observed (a detour may leave the window).
  if (const auto known = grid.known_bounds()) {
    Eigen::AlignedBox2i big = window.merged(*known);
    big.min() -= Eigen::Vector2i(m, m);
    big.max() += Eigen::Vector2i(m, m);
    if (!big.isApprox(window)) {
      const int first_expansions = r.expansions;
      r = plan_in(grid, big, start, goal, soft);
      r.expansions += first_expansions;
    }
  }
  return r;
}

PlanResult GlobalPlanner::plan_in(const OccupancyGrid& grid, const Eigen::AlignedBox2i& window_in,
                                  const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                                  std::span<const SoftDisc> soft) const {
  PlanResult r;
  const double res = grid.resolution();
  const double lethal = lethal_distance();
  // The distance field needs occupied cells up to lethal + cost distance outside the window.
  const int pad = static_cast<int>(std::ceil((lethal + options_.cost_distance_m) / res)) + 1;
  Eigen::AlignedBox2i field_window = window_in;
  field_window.min() -= Eigen::Vector2i(pad, pad);
  field_window.max() += Eigen::Vector2i(pad, pad);
  DistanceField field;
  field.compute(grid, field_window, lethal + options_.cost_distance_m + res);

  const int x0 = std::max(window_in.min().x(), 0), y0 = std::max(window_in.min().y(), 0);
  const int x1 = std::min(window_in.max().x(), grid.width() - 1);
  const int y1 = std::min(window_in.max().y(), grid.height() - 1);
  const int w = x1 - x0 + 1, h = y1 - y0 + 1;
  const Cell sc = grid.cell_of(start), gc = grid.cell_of(goal);
  auto in_window = [&](const Cell& c) { return c.x >= x0 && c.y >= y0 && c.x <= x1 && c.y <= y1; };
  if (!in_window(sc) || !in_window(gc)) {
    r.reason = "start or goal outside the search window";
    return r;
  }
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  auto idx = [&](int x, int y) { return static_cast<std::size_t>(y - y0) * w + static_cast<std::size_t>(x - x0); };

  // Per-cell cost factor (>= 0 extra per metre); < 0 marks lethal.
  std::vector<float> cost(n);
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const double d = field.at(Cell{x, y});
      float c;
      if (d < lethal) {
        c = -1.0f;
      } else {
        const double k = options_.cost_distance_m > 0.0
                             ? std::max(0.0, 1.0 - (d - lethal) / options_.cost_distance_m)
                             : 0.0;
        c = static_cast<float>(options_.cost_weight * k);
        if (!grid.known({x, y})) c += static_cast<float>(options_.unknown_cost);
      }
      cost[idx(x, y)] = c;
    }
  }
  for (const SoftDisc& disc : soft) {
    const Cell lo = grid.cell_of(disc.centre_m - Eigen::Vector2d::Constant(disc.radius_m));
    const Cell hi = grid.cell_of(disc.centre_m + Eigen::Vector2d::Constant(disc.radius_m));
    for (int y = std::max(lo.y, y0); y <= std::min(hi.y, y1); ++y) {
      for (int x = std::max(lo.x, x0); x <= std::min(hi.x, x1); ++x) {
        float& c = cost[idx(x, y)];
        if (c >= 0.0f && (grid.centre_of({x, y}) - disc.centre_m).norm() <= disc.radius_m) {
          c += static_cast<float>(options_.soft_disc_cost);
        }
      }
    }
  }
  if (cost[idx(gc.x, gc.y)] < 0.0f) {
    r.reason = "goal is within the robot's radius of an obstacle";
    return r;
  }
  // A lethal start (pushed next to an obstacle): let the search leave through lethal cells
  // within the lethal distance of the start, at a high price, so that the robot can back off.
  if (cost[idx(sc.x, sc.y)] < 0.0f) {
    r.start_in_collision = true;
    const int e = static_cast<int>(std::ceil(lethal / res)) + 1;
    for (int y = std::max(sc.y - e, y0); y <= std::min(sc.y + e, y1); ++y) {
      for (int x = std::max(sc.x - e, x0); x <= std::min(sc.x + e, x1); ++x) {
        float& c = cost[idx(x, y)];
        if (c < 0.0f && field.at(Cell{x, y}) > 0.5 * res) c = 20.0f;
      }
    }
  }

  std::vector<float> g(n, std::numeric_limits<float>::infinity());
  std::vector<std::int32_t> parent(n, -1);
  std::vector<std::uint8_t> closed(n, 0);
  std::priority_queue<Node, std::vector<Node>, std::greater<Node>> open;
  auto heuristic = [&](int x, int y) {  // octile distance (m), admissible (costs >= length) at weight 1
    const double dx = std::abs(x - gc.x), dy = std::abs(y - gc.y);
    return options_.heuristic_weight * res * (std::max(dx, dy) + (std::sqrt(2.0) - 1.0) * std::min(dx, dy));
  };
  const std::size_t s_i = idx(sc.x, sc.y), g_i = idx(gc.x, gc.y);
  g[s_i] = 0.0f;
  open.push({heuristic(sc.x, sc.y), static_cast<int>(s_i)});
  static constexpr int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
  static constexpr int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
  const double diag = std::sqrt(2.0) * res;
  bool found = false;
  while (!open.empty()) {
    const Node node = open.top();
    open.pop();
    const std::size_t i = static_cast<std::size_t>(node.index);
    if (closed[i]) continue;
    closed[i] = 1;
    if (++r.expansions > options_.max_expansions) {
      r.reason = "search gave up after " + std::to_string(options_.max_expansions) + " expansions";
      return r;
    }
    if (i == g_i) {
      found = true;
      break;
    }
    const int x = x0 + static_cast<int>(i % static_cast<std::size_t>(w));
    const int y = y0 + static_cast<int>(i / static_cast<std::size_t>(w));
    for (int k = 0; k < 8; ++k) {
      const int nx = x + kDx[k], ny = y + kDy[k];
      if (nx < x0 || ny < y0 || nx > x1 || ny > y1) continue;
      const std::size_t j = idx(nx, ny);
      if (closed[j] || cost[j] < 0.0f) continue;
      if (k >= 4 && (cost[idx(nx, y)] < 0.0f || cost[idx(x, ny)] < 0.0f)) continue;  // no corner cutting
      const double step = k < 4 ? res : diag;
      const double ng = g[i] + step * (1.0 + 0.5 * (cost[i] + cost[j]));
      if (ng < g[j]) {
        g[j] = static_cast<float>(ng);
        parent[j] = static_cast<std::int32_t>(i);
        open.push({ng + heuristic(nx, ny), static_cast<int>(j)});
      }
    }
  }
  if (!found) {
    r.reason = "no path: the goal is not reachable from the start";
    return r;
  }
  // Cell path, goal to start.
  std::vector<std::size_t> cells;
  for (std::int64_t i = static_cast<std::int64_t>(g_i); i >= 0; i = parent[static_cast<std::size_t>(i)]) {
    cells.push_back(static_cast<std::size_t>(i));
  }
  std::reverse(cells.begin(), cells.end());
  auto centre = [&](std::size_t i) {
    return grid.centre_of({x0 + static_cast<int>(i % static_cast<std::size_t>(w)),
                           y0 + static_cast<int>(i / static_cast<std::size_t>(w))});
  };
  // Line-of-sight shortcuts: from each kept point, jump to the last later cell (before the first
  // failure) whose straight segment stays on non-lethal cells no costlier than those it replaces.
  auto line_ok = [&](std::size_t a, std::size_t b, float max_cost) {
    const Eigen::Vector2d pa = centre(a), pb = centre(b);
    const int steps = static_cast<int>(std::ceil((pb - pa).norm() / (0.5 * res))) + 1;
    for (int k = 0; k <= steps; ++k) {
      const Cell c = grid.cell_of(pa + (pb - pa) * (static_cast<double>(k) / steps));
      if (!in_window(c)) return false;
      const float cc = cost[idx(c.x, c.y)];
      if (cc < 0.0f || cc > max_cost + 1e-3f) return false;
    }
    return true;
  };
  std::vector<Eigen::Vector2d> path{start};
  std::size_t a = 0;
  while (a + 1 < cells.size()) {
    std::size_t best = a + 1;
    float max_cost = std::max(cost[cells[a]], cost[cells[a + 1]]);
    for (std::size_t b = a + 2; b < cells.size(); ++b) {  // greedy: up to the first failure
      max_cost = std::max(max_cost, cost[cells[b]]);
      if (!line_ok(cells[a], cells[b], max_cost)) break;
      best = b;
    }
    path.push_back(centre(cells[best]));
    a = best;
  }
  path.back() = goal;
  if (path.size() == 1) path.push_back(goal);
  r.found = true;
  r.path = std::move(path);
  r.length_m = path_length(r.path);
  return r;
}

}  // namespace nav
