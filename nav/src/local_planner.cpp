#include "nav/local_planner.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace nav {
namespace {

double wrap(double a) {
  while (a > M_PI) a -= 2.0 * M_PI;
  while (a < -M_PI) a += 2.0 * M_PI;
  return a;
}

// The stretch of the path the rollouts can reach, with arc lengths.
struct Slice {
  std::vector<Eigen::Vector2d> pts;
  std::vector<double> arc;  // arc length from the slice's first point
};

struct Proj {
  std::size_t seg = 0;
  double dist = 0.0, arc = 0.0;
};

// Closest point on the slice, searched near segment `hint`.
Proj project(const Slice& s, const Eigen::Vector2d& p, std::size_t hint) {
  Proj best;
  best.dist = std::numeric_limits<double>::infinity();
  if (s.pts.size() < 2) {
    if (!s.pts.empty()) best.dist = (p - s.pts[0]).norm();
    return best;
  }
  const std::size_t nseg = s.pts.size() - 1;
  const std::size_t lo = hint > 3 ? hint - 3 : 0, hi = std::min(nseg, hint + 12);
  for (std::size_t i = lo; i < hi; ++i) {
    const Eigen::Vector2d a = s.pts[i], ab = s.pts[i + 1] - a;
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double d = (p - (a + t * ab)).norm();
    if (d < best.dist) best = {i, d, s.arc[i] + t * (s.arc[i + 1] - s.arc[i])};
  }
  return best;
}

}  // namespace

double LocalPlanner::static_clearance(const DistanceField& field, const Eigen::Vector2d& xy,
                                      double resolution_m) const {
  return field.at(xy) - options_.robot_radius_m - 0.5 * resolution_m;
}

LocalCommand LocalPlanner::choose(const LocalState& st, std::span<const Eigen::Vector2d> path,
                                  std::size_t path_index, double distance_to_goal_m,
                                  const DistanceField& field, std::span<const MovingObstacle> moving) const {
  const LocalPlannerOptions& o = options_;
  const double res = field.resolution();
  LocalCommand out;
  const double dt = o.period_s;
  const double v0 = std::clamp(st.v_mps, 0.0, o.max_speed_mps);
  const double w0 = std::clamp(st.omega_radps, -o.max_yaw_rate_radps, o.max_yaw_rate_radps);
  const double v_lo = std::max(0.0, v0 - o.max_decel_mps2 * dt);
  const double v_hi = std::min(o.max_speed_mps, v0 + o.max_accel_mps2 * dt);
  const double w_lo = std::max(-o.max_yaw_rate_radps, w0 - o.max_yaw_accel_radps2 * dt);
  const double w_hi = std::min(o.max_yaw_rate_radps, w0 + o.max_yaw_accel_radps2 * dt);
  const int steps = std::max(1, static_cast<int>(std::lround(o.horizon_s / o.rollout_step_s)));
  const double h = o.horizon_s / steps;

  // Path slice: from the robot's segment to what the horizon can reach plus a margin.
  Slice slice;
  if (!path.empty()) {
    const std::size_t first = std::min(path_index, path.size() - 1);
    const double reach = o.max_speed_mps * o.horizon_s + 1.5;
    double arc = 0.0;
    for (std::size_t i = first; i < path.size(); ++i) {
      if (i > first) arc += (path[i] - path[i - 1]).norm();
      slice.pts.push_back(path[i]);
      slice.arc.push_back(arc);
      if (arc > reach) break;
    }
  }
  const Eigen::Vector2d p0(st.x_m, st.y_m);
  const Proj proj0 = project(slice, p0, 0);
  const double s0 = proj0.arc;

  auto clearance_at = [&](const Eigen::Vector2d& p, double t) {
    double c = static_clearance(field, p, res);
    for (const MovingObstacle& m : moving) {
      const Eigen::Vector2d q = m.position_m + m.velocity_mps * t;
      c = std::min(c, (p - q).norm() - o.robot_radius_m - m.radius_m);
    }
    return c;
  };
  const double c_now = clearance_at(p0, 0.0);

  struct Candidate {
    double v, w, cost, clearance;
    bool within_caps;
  };
  std::vector<Candidate> candidates;
  const int nv = std::max(1, o.speed_samples), nw = std::max(1, o.yaw_rate_samples);
  std::vector<Eigen::Vector2d> pts(static_cast<std::size_t>(steps));
  // Speed samples: 0 when the window reaches it, then [max(v_lo, min_speed), v_hi].
  std::vector<double> speeds;
  const double v_start = std::max(v_lo, std::min(o.min_speed_mps, v_hi));
  if (v_lo <= 0.0) speeds.push_back(0.0);
  if (v_hi > 0.0 && v_hi >= o.min_speed_mps) {
    for (int iv = 0; iv < nv; ++iv) speeds.push_back(nv == 1 ? v_hi : v_start + (v_hi - v_start) * iv / (nv - 1));
  }
  if (speeds.empty()) speeds.push_back(v_lo);
  for (const double v : speeds) {
    for (int iw = 0; iw < nw; ++iw) {
      const double w = nw == 1 ? 0.5 * (w_lo + w_hi) : w_lo + (w_hi - w_lo) * iw / (nw - 1);
      double x = st.x_m, y = st.y_m, th = st.yaw_rad;
      bool ok = true;
      double min_c = std::numeric_limits<double>::infinity(), min_c_1s = min_c, prev_c = c_now;
      double cross = 0.0, dyn = 0.0;
      std::size_t hint = proj0.seg;
      Proj last{};
      for (int k = 0; k < steps; ++k) {
        if (std::abs(w) > 1e-6) {
          const double th1 = th + w * h;
          x += v / w * (std::sin(th1) - std::sin(th));
          y -= v / w * (std::cos(th1) - std::cos(th));
          th = th1;
        } else {
          x += v * h * std::cos(th);
          y += v * h * std::sin(th);
        }
        const double t = (k + 1) * h;
        const Eigen::Vector2d p(x, y);
        pts[static_cast<std::size_t>(k)] = p;
        const double c = clearance_at(p, t);
        if (c < o.safety_margin_m && (c_now >= o.safety_margin_m || c < prev_c - 1e-3)) {
          ok = false;  // into an obstacle (or, already too close, closer still)
          break;
        }
        prev_c = c;
        min_c = std::min(min_c, c);
        if (t <= 1.0 + 1e-9) min_c_1s = std::min(min_c_1s, c);
        for (const MovingObstacle& m : moving) {
          const double d = (p - (m.position_m + m.velocity_mps * t)).norm() - o.robot_radius_m - m.radius_m;
          dyn = std::max(dyn, std::max(0.0, 1.0 - d / o.dynamic_scale_m));
        }
        if (!slice.pts.empty()) {
          last = project(slice, p, hint);
          hint = last.seg;
          cross += last.dist;
        }
      }
      if (!ok) continue;
      double heading_err = 0.0;
      if (slice.pts.size() >= 2) {
        const Eigen::Vector2d tan = slice.pts[last.seg + 1] - slice.pts[last.seg];
        heading_err = std::abs(wrap(th - std::atan2(tan.y(), tan.x())));
      }
      const double progress = (last.arc - s0) / std::max(1e-3, o.max_speed_mps * o.horizon_s);
      const double span = std::max(1e-6, o.slow_clearance_m - o.safety_margin_m);
      const double cap_clear = o.max_speed_mps * std::clamp((min_c_1s - o.safety_margin_m) / span, 0.25, 1.0);
      const double cap_goal = std::sqrt(2.0 * o.goal_decel_mps2 * std::max(0.0, distance_to_goal_m));
      const bool within = v <= std::min(cap_clear, cap_goal) + 1e-9;
      const double cost = o.w_path * cross / steps + o.w_heading * heading_err / M_PI -
                          o.w_progress * progress +
                          o.w_clearance * (1.0 - std::min(min_c, o.clearance_scale_m) / o.clearance_scale_m) +
                          o.w_dynamic * dyn;
      candidates.push_back({v, w, cost, min_c, within});
    }
  }
  out.admissible = static_cast<int>(candidates.size());
  const Candidate* best = nullptr;
  for (const Candidate& c : candidates) {  // best within the speed caps
    if (c.within_caps && (!best || c.cost < best->cost)) best = &c;
  }
  if (!best) {  // every collision-free sample is faster than the caps: the slowest, best scored
    for (const Candidate& c : candidates) {
      if (!best || c.v < best->v - 1e-9 || (std::abs(c.v - best->v) <= 1e-9 && c.cost < best->cost)) best = &c;
    }
  }
  if (!best) {
    // No safe constant command: brake as hard as allowed, turning (within the window) the way
    // whose braking path keeps the most clearance.
    out.safe = false;
    out.v_mps = v_lo;
    out.omega_radps = std::clamp(0.0, w_lo, w_hi);
    out.clearance_m = c_now;
    double best_c = -std::numeric_limits<double>::infinity();
    for (int iw = 0; iw < nw; ++iw) {
      const double w = nw == 1 ? 0.5 * (w_lo + w_hi) : w_lo + (w_hi - w_lo) * iw / (nw - 1);
      double x = st.x_m, y = st.y_m, th = st.yaw_rad, v = v_lo, min_c = std::numeric_limits<double>::infinity();
      for (int k = 0; k < steps && v > 0.0; ++k) {
        x += v * h * std::cos(th + 0.5 * w * h);
        y += v * h * std::sin(th + 0.5 * w * h);
        th += w * h;
        v = std::max(0.0, v - o.max_decel_mps2 * h);
        min_c = std::min(min_c, clearance_at({x, y}, (k + 1) * h));
      }
      if (min_c > best_c + 1e-9 || (std::abs(min_c - best_c) <= 1e-9 && std::abs(w) < std::abs(out.omega_radps))) {
        best_c = min_c;
        out.omega_radps = w;
      }
    }
    return out;
  }
  out.safe = true;
  out.v_mps = best->v;
  out.omega_radps = best->w;
  out.clearance_m = best->clearance;
  double x = st.x_m, y = st.y_m, th = st.yaw_rad;
  out.rollout.push_back(p0);
  for (int k = 0; k < steps; ++k) {
    x += best->v * h * std::cos(th + 0.5 * best->w * h);
    y += best->v * h * std::sin(th + 0.5 * best->w * h);
    th += best->w * h;
    out.rollout.emplace_back(x, y);
  }
  return out;
}

}  // namespace nav
