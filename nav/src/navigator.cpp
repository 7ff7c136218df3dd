#include "nav/navigator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>

#include "nav/distance_field.hpp"

namespace nav {
namespace {

// Heading about z: the direction of the body's x axis in the world's xy plane.
double yaw_of(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

double wrap(double a) {
  while (a > M_PI) a -= 2.0 * M_PI;
  while (a < -M_PI) a += 2.0 * M_PI;
  return a;
}

class NavigatorImpl final : public Navigator {
 public:
  explicit NavigatorImpl(const NavigatorOptions& options)
      : options_(options),
        grid_(options.grid),
        planner_(options.planner),
        local_(options.local),
        tracker_(options.tracker) {}

  SetGoalResult set_goal(const Goal& goal) override {
    std::lock_guard lock(mutex_);
    SetGoalResult r;
    if (!std::isfinite(goal.x_m) || !std::isfinite(goal.y_m) ||
        (goal.yaw_rad && !std::isfinite(*goal.yaw_rad))) {
      r.reason = "goal has a non-finite coordinate";
      return r;
    }
    if (!pose_) {
      r.reason = "not tracking: no pose yet";
      return r;
    }
    if (!tracking_ok_) {
      r.reason = "not tracking: the SLAM has lost tracking";
      return r;
    }
    const Eigen::Vector2d g(goal.x_m, goal.y_m);
    if (!grid_.contains(g)) {
      const auto& o = options_.grid;
      const Eigen::Vector2d hi = o.origin_xy_m + o.resolution_m * Eigen::Vector2d(o.width_cells, o.height_cells);
      r.reason = "goal is outside the map (x in [" + num(o.origin_xy_m.x()) + ", " + num(hi.x()) + "], y in [" +
                 num(o.origin_xy_m.y()) + ", " + num(hi.y()) + "] m)";
      return r;
    }
    if (occupied_within(g, options_.planner.robot_radius_m)) {
      r.reason = "goal is inside an obstacle (an occupied cell within the robot's radius, " +
                 num(options_.planner.robot_radius_m) + " m)";
      return r;
    }
    if (active()) {
      r.preempted_goal_id = status_.goal_id;
      finish(api::GoalStatus::kCanceled, "preempted by goal " + std::to_string(next_goal_id_));
    }
    goal_ = goal;
    status_ = GoalStatus{};
    status_.goal_id = next_goal_id_++;
    status_.state = api::GoalStatus::kAccepted;
    path_.clear();
    path_index_ = 0;
    blocked_since_.reset();
    lost_since_.reset();
    last_plan_t_.reset();
    r.accepted = true;
    r.goal_id = status_.goal_id;
    return r;
  }

  void cancel(const std::string& reason) override {
    std::lock_guard lock(mutex_);
    if (active()) finish(api::GoalStatus::kCanceled, reason);
  }

  void update_pose(api::Time t, const Eigen::Isometry3d& T_world_body, bool tracking_ok) override {
    std::lock_guard lock(mutex_);
    if (!T_world_body.matrix().allFinite()) {  // unusable: as if tracking were lost
      tracking_ok_ = false;
      return;
    }
    pose_t_ = t;
    pose_ = T_world_body;
    tracking_ok_ = tracking_ok;
  }

  bool apply_correction(const Eigen::Isometry3d& T_new_old) override {
    std::lock_guard lock(mutex_);
    if (!T_new_old.matrix().allFinite()) return false;
    // The planar part: heading about z and the xy shift.
    Eigen::Isometry2d T = Eigen::Isometry2d::Identity();
    T.linear() = Eigen::Rotation2Dd(yaw_of(T_new_old)).toRotationMatrix();
    T.translation() = T_new_old.translation().head<2>();
    grid_.transform(T);
    tracker_.clear();
    path_.clear();  // step() plans again on an empty path
    path_index_ = 0;
    last_plan_t_.reset();
    if (pose_) pose_ = T_new_old * *pose_;  // until the next update_pose
    return true;
  }

  GridUpdateStats update_depth(api::Time t, const api::Image& depth, const api::CameraIntrinsics& K,
                               const Eigen::Isometry3d& T_world_camera) override {
    std::lock_guard lock(mutex_);
    GridUpdateStats s = grid_.integrate_depth(t, depth, K, T_world_camera);
    if (!s.rejected) {
      const Eigen::Vector2d centre = pose_ ? Eigen::Vector2d(pose_->translation().head<2>())
                                           : Eigen::Vector2d(T_world_camera.translation().head<2>());
      tracker_.update(t, grid_, centre);
    }
    return s;
  }

  StepResult step(api::Time now) override {
    std::lock_guard lock(mutex_);
    StepResult r;
    const bool fresh_cmd = last_step_t_ && api::seconds_between(now, *last_step_t_) < 0.5;
    last_step_t_ = now;
    if (!fresh_cmd) last_v_ = last_w_ = 0.0;
    if (!active()) {
      r.drive = false;
      r.status = status_;
      last_v_ = last_w_ = 0.0;
      return r;
    }
    r.drive = true;
    // Pose and tracking: stop at once when lost, abort when lost too long.
    const bool pose_ok = pose_ && tracking_ok_ && api::seconds_between(now, *pose_t_) <= options_.pose_timeout_s;
    if (!pose_ok) {
      if (!lost_since_) lost_since_ = now;
      if (api::seconds_between(now, *lost_since_) > options_.tracking_lost_timeout_s) {
        finish(api::GoalStatus::kAborted, !pose_ || !tracking_ok_ ? "tracking lost" : "no pose received");
        r.drive = false;
      }
      stop(r);
      return r;
    }
    lost_since_.reset();
    const Eigen::Vector2d p = pose_->translation().head<2>();
    const double yaw = yaw_of(*pose_);
    const Eigen::Vector2d goal(goal_.x_m, goal_.y_m);

    // Local distance field around the robot.
    const double res = grid_.resolution();
    const int half = static_cast<int>(std::ceil(options_.local_window_m / res));
    const Cell c = grid_.cell_of(p);
    local_field_.compute(grid_, Eigen::AlignedBox2i(Eigen::Vector2i(c.x - half, c.y - half),
                                                    Eigen::Vector2i(c.x + half, c.y + half)),
                         options_.local_window_m);

    // Reached?
    if ((p - goal).norm() <= options_.goal_tolerance_m) {
      if (!goal_.yaw_rad) {
        finish(api::GoalStatus::kSucceeded, "");
        r.drive = false;
        stop(r);
        return r;
      }
      const double e = wrap(*goal_.yaw_rad - yaw);
      if (std::abs(e) <= options_.yaw_tolerance_rad) {
        finish(api::GoalStatus::kSucceeded, "");
        r.drive = false;
        stop(r);
        return r;
      }
      const auto& lo = options_.local;
      const double w = std::clamp(options_.heading_gain * e, -lo.max_yaw_rate_radps, lo.max_yaw_rate_radps);
      const double dw = lo.max_yaw_accel_radps2 * lo.period_s;
      set_command(r, std::max(0.0, last_v_ - lo.max_decel_mps2 * lo.period_s), std::clamp(w, last_w_ - dw, last_w_ + dw));
      progress(p);
      r.status = status_;
      return r;
    }

    // Global plan: on acceptance, when blocked, and periodically.
    const bool blocked = path_blocked();
    const bool due = !last_plan_t_ || api::seconds_between(now, *last_plan_t_) >= options_.replan_period_s;
    if (status_.state == api::GoalStatus::kAccepted || blocked || due || path_.empty()) {
      std::vector<SoftDisc> soft;
      if (options_.predict_for_planner_s > 0.0) {
        for (const MovingObstacle& m : tracker_.moving_near(now, p)) {
          for (double t = 0.5; t <= options_.predict_for_planner_s + 1e-9; t += 0.5) {
            soft.push_back({m.position_m + m.velocity_mps * t, m.radius_m + options_.planner.robot_radius_m});
          }
        }
      }
      PlanResult plan = planner_.plan(grid_, p, goal, soft);
      last_plan_t_ = now;
      r.replanned = true;
      if (plan.found) {
        path_ = resample_path(plan.path, options_.path_spacing_m);
        path_index_ = 0;
        if (status_.state == api::GoalStatus::kAccepted) status_.state = api::GoalStatus::kActive;
      } else if (status_.state == api::GoalStatus::kAccepted) {
        finish(api::GoalStatus::kAborted, "unreachable: " + plan.reason);
        r.drive = false;
        stop(r);
        return r;
      } else if (blocked || path_.empty()) {
        path_.clear();  // the old path runs into an obstacle: do not follow it
      }
    }
    if (path_.empty()) {
      if (!blocked_since_) blocked_since_ = now;
      if (api::seconds_between(now, *blocked_since_) > options_.blocked_timeout_s) {
        finish(api::GoalStatus::kAborted, "blocked too long: no path for " + num(options_.blocked_timeout_s) + " s");
        r.drive = false;
      }
      r.safe = false;
      stop(r);
      return r;
    }

    // Local planner.
    const PathProjection pr = project_on_path(path_, p, path_index_ > 5 ? path_index_ - 5 : 0, path_index_ + 40);
    path_index_ = pr.segment;
    const double remaining = remaining_from(pr);
    LocalState st{p.x(), p.y(), yaw, last_v_, last_w_};
    const std::vector<MovingObstacle> moving = tracker_.moving_near(now, p);
    const LocalCommand cmd = local_.choose(st, path_, path_index_, remaining, local_field_, moving);
    r.safe = cmd.safe;
    r.clearance_m = cmd.clearance_m;
    if (!cmd.safe) {
      if (!blocked_since_) blocked_since_ = now;
      if (api::seconds_between(now, *blocked_since_) > options_.blocked_timeout_s) {
        finish(api::GoalStatus::kAborted,
               "blocked too long: no safe command for " + num(options_.blocked_timeout_s) + " s");
        r.drive = false;
        stop(r);
        return r;
      }
    } else {
      blocked_since_.reset();
    }
    set_command(r, cmd.v_mps, cmd.omega_radps);
    speed_avg_ = 0.8 * speed_avg_ + 0.2 * std::abs(cmd.v_mps);
    status_.distance_remaining_m = remaining;
    status_.eta_s = remaining / std::max(speed_avg_, 0.5 * options_.local.max_speed_mps);
    r.status = status_;
    return r;
  }

  GoalStatus status() const override {
    std::lock_guard lock(mutex_);
    return status_;
  }
  GridSnapshot grid_snapshot() const override {
    std::lock_guard lock(mutex_);
    return grid_.snapshot(true);
  }
  std::vector<Eigen::Vector2d> planned_path() const override {
    std::lock_guard lock(mutex_);
    return active() ? path_ : std::vector<Eigen::Vector2d>{};
  }
  std::vector<TrackedObstacle> tracked_obstacles() const override {
    std::lock_guard lock(mutex_);
    return tracker_.tracks();
  }

 private:
  static std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", v);
    return buf;
  }
  bool active() const {
    return status_.goal_id != 0 &&
           (status_.state == api::GoalStatus::kAccepted || status_.state == api::GoalStatus::kActive);
  }
  void finish(api::GoalStatus state, const std::string& reason) {
    status_.state = state;
    status_.reason = reason;
    if (state == api::GoalStatus::kSucceeded) {
      status_.distance_remaining_m = 0.0;
      status_.eta_s = 0.0;
    }
    path_.clear();
  }
  void set_command(StepResult& r, double v, double w) {
    r.v_mps = v;
    r.omega_radps = w;
    last_v_ = v;
    last_w_ = w;
  }
  // Zero command; the status as it stands.
  void stop(StepResult& r) {
    set_command(r, 0.0, 0.0);
    r.status = status_;
  }
  bool occupied_within(const Eigen::Vector2d& xy, double radius) const {
    const Cell lo = grid_.cell_of(xy - Eigen::Vector2d::Constant(radius));
    const Cell hi = grid_.cell_of(xy + Eigen::Vector2d::Constant(radius));
    for (int y = lo.y; y <= hi.y; ++y) {
      for (int x = lo.x; x <= hi.x; ++x) {
        if (grid_.occupied({x, y}) && (grid_.centre_of({x, y}) - xy).norm() <= radius) return true;
      }
    }
    return false;
  }
  // Whether the path ahead (within the local field) runs through a lethal cell.
  bool path_blocked() const {
    if (path_.empty()) return false;
    const double lethal = planner_.lethal_distance();
    double along = 0.0;
    for (std::size_t i = path_index_ + 1; i < path_.size(); ++i) {
      along += (path_[i] - path_[i - 1]).norm();
      if (along > options_.local_window_m - 1.0) break;
      if (local_field_.at(path_[i]) < lethal) return true;
    }
    return false;
  }
  double remaining_from(const PathProjection& pr) const {
    double d = 0.0;
    if (path_.size() < 2) return 0.0;
    d += (1.0 - pr.t) * (path_[pr.segment + 1] - path_[pr.segment]).norm();
    for (std::size_t i = pr.segment + 1; i + 1 < path_.size(); ++i) d += (path_[i + 1] - path_[i]).norm();
    return d;
  }
  void progress(const Eigen::Vector2d& p) {
    status_.distance_remaining_m = (p - Eigen::Vector2d(goal_.x_m, goal_.y_m)).norm();
    status_.eta_s = 0.0;
  }

  NavigatorOptions options_;
  mutable std::mutex mutex_;
  OccupancyGrid grid_;
  GlobalPlanner planner_;
  LocalPlanner local_;
  ObstacleTracker tracker_;
  DistanceField local_field_;

  std::optional<Eigen::Isometry3d> pose_;
  std::optional<api::Time> pose_t_;
  bool tracking_ok_ = false;

  Goal goal_;
  GoalStatus status_;
  std::uint64_t next_goal_id_ = 1;
  std::vector<Eigen::Vector2d> path_;
  std::size_t path_index_ = 0;
  std::optional<api::Time> last_plan_t_, blocked_since_, lost_since_, last_step_t_;
  double last_v_ = 0.0, last_w_ = 0.0, speed_avg_ = 0.0;
};

}  // namespace

std::unique_ptr<Navigator> create_navigator(const NavigatorOptions& options) {
  return std::make_unique<NavigatorImpl>(options);
}

}  // namespace nav
