#include "sim/path_builder.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sim {
namespace {

// Pose after driving s metres along a segment of curvature k from (xy, yaw).
PlanarPose along(const Eigen::Vector2d& xy, double yaw, double k, double s) {
  PlanarPose p;
  if (std::abs(k) < 1e-12) {
    p.x_m = xy.x() + s * std::cos(yaw);
    p.y_m = xy.y() + s * std::sin(yaw);
    p.yaw_rad = yaw;
  } else {
    p.yaw_rad = yaw + k * s;
    p.x_m = xy.x() + (std::sin(p.yaw_rad) - std::sin(yaw)) / k;
    p.y_m = xy.y() - (std::cos(p.yaw_rad) - std::cos(yaw)) / k;
  }
  return p;
}

// Time-optimal trapezoidal profile of a move of `distance` (> 0) at rate limit `vmax` and
// acceleration `a`, sampled: position after time t.
struct Trapezoid {
  double distance, vmax, a, t_acc, t_total;
  Trapezoid(double d, double v, double acc) : distance(d), vmax(v), a(acc) {
    t_acc = vmax / a;
    if (a * t_acc * t_acc > distance) {  // never reaches vmax: triangle
      t_acc = std::sqrt(distance / a);
      vmax = a * t_acc;
    }
    t_total = 2.0 * t_acc + (distance - a * t_acc * t_acc) / vmax;
  }
  double at(double t) const {
    t = std::clamp(t, 0.0, t_total);
    if (t < t_acc) return 0.5 * a * t * t;
    const double d_acc = 0.5 * a * t_acc * t_acc;
    if (t < t_total - t_acc) return d_acc + vmax * (t - t_acc);
    const double r = t_total - t;
    return distance - 0.5 * a * r * r;
  }
};

}  // namespace

PathBuilder::PathBuilder(const Eigen::Vector2d& start_xy, double start_yaw_rad,
                         const MotionLimits& limits)
    : limits_(limits), xy_(start_xy), yaw_(start_yaw_rad) {
  if (!(limits.cruise_mps > 0.0) || !(limits.accel_mps2 > 0.0) ||
      !(limits.max_yaw_rate_radps > 0.0) || !(limits.yaw_accel_radps2 > 0.0) ||
      !(limits.max_lateral_accel_mps2 > 0.0)) {
    throw std::invalid_argument("path builder: limits must be > 0");
  }
}

void PathBuilder::push(Segment s) {
  s.start_xy = xy_;
  s.start_yaw = yaw_;
  if (s.kind == Segment::Kind::kStraight || s.kind == Segment::Kind::kArc) {
    const PlanarPose end = along(xy_, yaw_, s.curvature, s.length);
    xy_ = {end.x_m, end.y_m};
    yaw_ = end.yaw_rad;
  } else if (s.kind == Segment::Kind::kSpin) {
    yaw_ += s.length;
  }
  segments_.push_back(s);
}

PathBuilder& PathBuilder::wait(double seconds) {
  if (seconds > 0.0) push({Segment::Kind::kWait, seconds, 0.0, 0.0, {}, 0.0});
  return *this;
}

PathBuilder& PathBuilder::straight(double length_m) {
  if (length_m < 0.0) throw std::invalid_argument("path builder: negative straight");
  if (length_m > 1e-9) push({Segment::Kind::kStraight, length_m, 0.0, limits_.cruise_mps, {}, 0.0});
  return *this;
}

PathBuilder& PathBuilder::arc(double radius_m, double angle_rad) {
  if (!(radius_m > 0.0)) throw std::invalid_argument("path builder: arc radius must be > 0");
  if (std::abs(angle_rad) < 1e-12) return *this;
  const double k = (angle_rad > 0 ? 1.0 : -1.0) / radius_m;
  const double v = std::min({limits_.cruise_mps, limits_.max_yaw_rate_radps * radius_m,
                             std::sqrt(limits_.max_lateral_accel_mps2 * radius_m)});
  push({Segment::Kind::kArc, std::abs(angle_rad) * radius_m, k, v, {}, 0.0});
  return *this;
}

PathBuilder& PathBuilder::spin(double angle_rad) {
  if (std::abs(angle_rad) > 1e-9) push({Segment::Kind::kSpin, angle_rad, 0.0, 0.0, {}, 0.0});
  return *this;
}

PathBuilder& PathBuilder::cruise(double mps) {
  if (!(mps > 0.0)) throw std::invalid_argument("path builder: cruise speed must be > 0");
  limits_.cruise_mps = mps;
  return *this;
}

PathBuilder& PathBuilder::polyline(const std::vector<Eigen::Vector2d>& points, double r) {
  if (points.empty()) return *this;
  std::vector<Eigen::Vector2d> pts{xy_};
  for (const auto& p : points) {
    if ((p - pts.back()).norm() > 1e-9) pts.push_back(p);
  }
  if (pts.size() < 2) return *this;
  // Face the first edge.
  const Eigen::Vector2d d0 = (pts[1] - pts[0]).normalized();
  spin(std::remainder(std::atan2(d0.y(), d0.x()) - yaw_, 2.0 * M_PI));
  double trim_start = 0.0;  // length of the current edge taken by the previous corner
  for (std::size_t i = 1; i < pts.size(); ++i) {
    const Eigen::Vector2d edge = pts[i] - pts[i - 1];
    const double length = edge.norm();
    double trim_end = 0.0, turn = 0.0;
    if (i + 1 < pts.size()) {
      const Eigen::Vector2d next = pts[i + 1] - pts[i];
      turn = std::remainder(std::atan2(next.y(), next.x()) - std::atan2(edge.y(), edge.x()), 2.0 * M_PI);
      trim_end = r * std::tan(0.5 * std::abs(turn));
    }
    if (trim_start + trim_end > length + 1e-9 ||
        (i + 1 < pts.size() && trim_end > (pts[i + 1] - pts[i]).norm() + 1e-9)) {
      throw std::invalid_argument("path builder: corner radius too large for the polyline");
    }
    straight(length - trim_start - trim_end);
    if (turn != 0.0) arc(r, turn);
    trim_start = trim_end;
  }
  return *this;
}

std::vector<PlanarPose> PathBuilder::build(double dt) const {
  std::vector<PlanarPose> out;
  double t0 = 0.0;
  out.push_back({0.0, xy_.x(), xy_.y(), yaw_});
  if (!segments_.empty()) out.back() = {0.0, segments_[0].start_xy.x(), segments_[0].start_xy.y(), segments_[0].start_yaw};
  auto emit = [&](double t, const PlanarPose& p) {
    if (t > out.back().t_s + 1e-9) out.push_back({t, p.x_m, p.y_m, p.yaw_rad});
  };
  std::size_t i = 0;
  while (i < segments_.size()) {
    const Segment& s = segments_[i];
    if (s.kind == Segment::Kind::kWait) {
      const PlanarPose p{0, s.start_xy.x(), s.start_xy.y(), s.start_yaw};
      for (double t = dt; t < s.length; t += dt) emit(t0 + t, p);
      t0 += s.length;
      emit(t0, p);
      ++i;
      continue;
    }
    if (s.kind == Segment::Kind::kSpin) {
      const Trapezoid prof(std::abs(s.length), limits_.max_yaw_rate_radps, limits_.yaw_accel_radps2);
      const double sign = s.length > 0 ? 1.0 : -1.0;
      for (double t = dt; t < prof.t_total; t += dt) {
        emit(t0 + t, {0, s.start_xy.x(), s.start_xy.y(), s.start_yaw + sign * prof.at(t)});
      }
      t0 += prof.t_total;
      emit(t0, {0, s.start_xy.x(), s.start_xy.y(), s.start_yaw + s.length});
      ++i;
      continue;
    }
    // A run of consecutive straights and arcs, driven without stopping: speed caps per segment,
    // a forward pass for acceleration and a backward pass for braking on a 1 cm grid.
    std::size_t j = i;
    while (j < segments_.size() && (segments_[j].kind == Segment::Kind::kStraight ||
                                    segments_[j].kind == Segment::Kind::kArc)) {
      ++j;
    }
    constexpr double ds = 0.01;
    std::vector<double> s_grid{0.0}, cap{0.0};
    std::vector<std::size_t> seg_of{i};
    double total = 0.0;
    for (std::size_t k = i; k < j; ++k) {
      const int n = std::max(1, static_cast<int>(std::ceil(segments_[k].length / ds)));
      for (int m = 1; m <= n; ++m) {
        s_grid.push_back(total + segments_[k].length * m / n);
        cap.push_back(segments_[k].cruise);
        seg_of.push_back(k);
      }
      total += segments_[k].length;
    }
    cap.back() = 0.0;
    std::vector<double> v(cap.size(), 0.0);
    const double a = limits_.accel_mps2;
    for (std::size_t k = 1; k < v.size(); ++k) {
      const double step = s_grid[k] - s_grid[k - 1];
      v[k] = std::min(cap[k], std::sqrt(v[k - 1] * v[k - 1] + 2 * a * step));
    }
    for (std::size_t k = v.size() - 1; k-- > 0;) {
      const double step = s_grid[k + 1] - s_grid[k];
      v[k] = std::min(v[k], std::sqrt(v[k + 1] * v[k + 1] + 2 * a * step));
    }
    // Time at each grid point (constant acceleration between grid points).
    std::vector<double> time(v.size(), 0.0);
    for (std::size_t k = 1; k < v.size(); ++k) {
      const double step = s_grid[k] - s_grid[k - 1];
      time[k] = time[k - 1] + 2.0 * step / std::max(v[k] + v[k - 1], 1e-9);
    }
    std::vector<double> seg_start(j - i + 1, 0.0);
    for (std::size_t k = i; k < j; ++k) seg_start[k - i + 1] = seg_start[k - i] + segments_[k].length;
    const auto pose_at_s = [&](double s_run) {
      std::size_t k = i;
      while (k + 1 < j && s_run > seg_start[k - i + 1]) ++k;
      const Segment& seg = segments_[k];
      return along(seg.start_xy, seg.start_yaw, seg.curvature,
                   std::clamp(s_run - seg_start[k - i], 0.0, seg.length));
    };
    std::size_t g = 1;
    for (double t = dt; t < time.back(); t += dt) {
      while (g + 1 < time.size() && time[g] < t) ++g;
      // Within grid step g-1 -> g under constant acceleration.
      const double h = time[g] - time[g - 1];
      const double tau = t - time[g - 1];
      const double acc = h > 0 ? (v[g] - v[g - 1]) / h : 0.0;
      const double s_run = s_grid[g - 1] + v[g - 1] * tau + 0.5 * acc * tau * tau;
      emit(t0 + t, pose_at_s(std::min(s_run, total)));
    }
    t0 += time.back();
    emit(t0, pose_at_s(total));
    i = j;
  }
  return out;
}

}  // namespace sim
