#include "nav/obstacle_tracker.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace nav {

void ObstacleTracker::update(api::Time t, const OccupancyGrid& grid, const Eigen::Vector2d& centre_xy) {
  const double res = grid.resolution();
  const Cell lo = grid.cell_of(centre_xy - Eigen::Vector2d::Constant(options_.window_m));
  const Cell hi = grid.cell_of(centre_xy + Eigen::Vector2d::Constant(options_.window_m));
  const int x0 = std::max(lo.x, 0), y0 = std::max(lo.y, 0);
  const int x1 = std::min(hi.x, grid.width() - 1), y1 = std::min(hi.y, grid.height() - 1);
  struct Cluster {
    Eigen::Vector2d centroid;
    double radius;
    double fresh;
    bool used = false;
  };
  std::vector<Cluster> clusters;
  if (x1 >= x0 && y1 >= y0) {
    const int w = x1 - x0 + 1, h = y1 - y0 + 1;
    label_.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), -1);
    std::vector<Cell> stack, members;
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const std::size_t i0 = static_cast<std::size_t>(y - y0) * w + static_cast<std::size_t>(x - x0);
        if (label_[i0] >= 0 || !grid.occupied({x, y})) continue;
        members.clear();
        stack.assign(1, Cell{x, y});
        label_[i0] = 1;
        int min_x = x, max_x = x, min_y = y, max_y = y;
        while (!stack.empty()) {
          const Cell c = stack.back();
          stack.pop_back();
          members.push_back(c);
          min_x = std::min(min_x, c.x), max_x = std::max(max_x, c.x);
          min_y = std::min(min_y, c.y), max_y = std::max(max_y, c.y);
          for (int dy = -1; dy <= 1; ++dy) {
            for (int dx = -1; dx <= 1; ++dx) {
              const Cell n{c.x + dx, c.y + dy};
              if (n.x < x0 || n.y < y0 || n.x > x1 || n.y > y1) continue;
              const std::size_t j = static_cast<std::size_t>(n.y - y0) * w + static_cast<std::size_t>(n.x - x0);
              if (label_[j] >= 0 || !grid.occupied(n)) continue;
              label_[j] = 1;
              stack.push_back(n);
            }
          }
        }
        const double extent = res * std::max(max_x - min_x + 1, max_y - min_y + 1);
        // Touching the window's edge: its true extent is unknown, so it is not trusted either.
        const bool clipped = (min_x == x0 && x0 > 0) || (min_y == y0 && y0 > 0) ||
                             (max_x == x1 && x1 < grid.width() - 1) || (max_y == y1 && y1 < grid.height() - 1);
        if (static_cast<int>(members.size()) < options_.min_cells || extent > options_.max_extent_m || clipped) continue;
        Eigen::Vector2d sum = Eigen::Vector2d::Zero();
        int fresh = 0;
        for (const Cell& c : members) {
          sum += grid.centre_of(c);
          fresh += t.seconds() - grid.last_free_time(c) <= options_.recent_free_s;
        }
        const Eigen::Vector2d centroid = sum / static_cast<double>(members.size());
        double r = 0.0;
        for (const Cell& c : members) r = std::max(r, (grid.centre_of(c) - centroid).norm());
        clusters.push_back({centroid, r + 0.5 * res, static_cast<double>(fresh) / static_cast<double>(members.size())});
      }
    }
  }

  const double dt = last_t_ ? std::max(0.0, api::seconds_between(t, *last_t_)) : 0.0;
  last_t_ = t;
  // Greedy nearest-neighbour association, tracks in order of age (oldest first).
  std::sort(tracks_.begin(), tracks_.end(), [](const auto& a, const auto& b) { return a.updates > b.updates; });
  for (TrackedObstacle& tr : tracks_) {
    const Eigen::Vector2d pred = tr.position_m + tr.velocity_mps * dt;
    Cluster* best = nullptr;
    double best_d = options_.gate_m;
    for (Cluster& c : clusters) {
      if (c.used) continue;
      const double d = (c.centroid - pred).norm();
      if (d < best_d) best_d = d, best = &c;
    }
    if (!best) continue;
    best->used = true;
    const Eigen::Vector2d residual = best->centroid - pred;
    tr.position_m = pred + options_.alpha * residual;
    if (dt > 1e-6) tr.velocity_mps += (options_.beta / dt) * residual;
    if (tr.velocity_mps.norm() > options_.max_speed_mps) {
      tr.velocity_mps *= options_.max_speed_mps / tr.velocity_mps.norm();
    }
    tr.radius_m = best->radius;
    tr.last_seen = t;
    ++tr.updates;
    tr.fresh_fraction = 0.7 * tr.fresh_fraction + 0.3 * best->fresh;
    tr.moving = tr.updates >= options_.min_updates && tr.velocity_mps.norm() > options_.moving_speed_mps &&
                tr.fresh_fraction >= options_.min_fresh_fraction;
  }
  tracks_.erase(std::remove_if(tracks_.begin(), tracks_.end(),
                               [&](const TrackedObstacle& tr) {
                                 return api::seconds_between(t, tr.last_seen) > options_.drop_after_s;
                               }),
                tracks_.end());
  for (const Cluster& c : clusters) {
    if (c.used) continue;
    TrackedObstacle tr;
    tr.id = next_id_++;
    tr.position_m = c.centroid;
    tr.radius_m = c.radius;
    tr.fresh_fraction = c.fresh;
    tr.updates = 1;
    tr.last_seen = t;
    tracks_.push_back(tr);
  }
}

std::vector<MovingObstacle> ObstacleTracker::moving(api::Time t) const {
  std::vector<MovingObstacle> out;
  for (const TrackedObstacle& tr : tracks_) {
    if (!tr.moving) continue;
    const double age = std::max(0.0, api::seconds_between(t, tr.last_seen));
    out.push_back({tr.position_m + tr.velocity_mps * age, tr.velocity_mps, tr.radius_m});
  }
  return out;
}

std::vector<MovingObstacle> ObstacleTracker::moving_near(api::Time t, const Eigen::Vector2d& xy) const {
  std::vector<MovingObstacle> out = moving(t);
  std::sort(out.begin(), out.end(), [&](const MovingObstacle& a, const MovingObstacle& b) {
    return (a.position_m - xy).squaredNorm() < (b.position_m - xy).squaredNorm();
  });
  if (out.size() > options_.max_moving) out.resize(options_.max_moving);
  return out;
}

}  // namespace nav
