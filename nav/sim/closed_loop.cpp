#include "nav/sim/closed_loop.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <ctime>

#include "sim/recorder.hpp"
#include "sim/render/renderer.hpp"
#include "sim/render/rng.hpp"
#include "sim/render/scene_builder.hpp"
#include "sim/scenario.hpp"
#include "sim/world.hpp"
#include "slam/geometry/se3.hpp"
#include "slam/odometry/wheel_odometry.hpp"

namespace nav {
namespace {

using Eigen::Vector2d;

double segment_distance(const Vector2d& p, const Vector2d& a, const Vector2d& b) {
  const Vector2d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double s = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + s * ab - p).norm();
}

// Distance between two polygons' boundaries (0 is left to Scene::collides for overlaps).
double polygon_gap(const std::vector<Vector2d>& p, const std::vector<Vector2d>& q) {
  double d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (std::size_t j = 0; j < q.size(); ++j) {
      d = std::min(d, segment_distance(p[i], q[j], q[(j + 1) % q.size()]));
      d = std::min(d, segment_distance(q[j], p[i], p[(i + 1) % p.size()]));
    }
  }
  return d;
}

std::vector<Vector2d> body_polygon(double x, double y, double yaw, double length, double width) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  std::vector<Vector2d> out;
  for (const auto& [u, v] : {std::pair{0.5, 0.5}, {-0.5, 0.5}, {-0.5, -0.5}, {0.5, -0.5}}) {
    const double lx = u * length, ly = v * width;
    out.emplace_back(x + c * lx - s * ly, y + s * lx + c * ly);
  }
  return out;
}

double polyline_distance(const std::vector<Vector2d>& path, const Vector2d& p) {
  if (path.empty()) return std::numeric_limits<double>::quiet_NaN();
  if (path.size() == 1) return (path[0] - p).norm();
  double d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < path.size(); ++i) d = std::min(d, segment_distance(p, path[i], path[i + 1]));
  return d;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

Eigen::Isometry3d to_isometry(const api::StampedPose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(p.q_xyzw[3], p.q_xyzw[0], p.q_xyzw[1], p.q_xyzw[2]).normalized().toRotationMatrix();
  T.translation() = p.p;
  return T;
}

}  // namespace

std::vector<Goal> default_goals(const std::string& scenario) {
  if (scenario == "dyn_person") return {{30.0, -1.0, std::nullopt}};
  if (scenario == "dyn_car") return {{30.0, 1.75, std::nullopt}};
  if (scenario == "snow_road") return {{26.0, 1.5, std::nullopt}, {40.0, 1.5, std::nullopt}, {52.0, -1.0, std::nullopt}};
  if (scenario == "static") return {{15.0, -1.0, std::nullopt}, {30.0, 1.5, std::nullopt}};
  throw std::invalid_argument("unknown navigation scenario '" + scenario +
                              "' (dyn_person, dyn_car, snow_road, static)");
}

ClosedLoopResult run_closed_loop(const ClosedLoopOptions& options) {
  const std::vector<Goal> goals = options.goals.empty() ? default_goals(options.scenario) : options.goals;
  sim::ScenarioOptions so;
  so.seed = options.seed;
  // `static`: the road world of dyn_person (same camera, start) without the person.
  sim::Scenario scenario = sim::make_scenario(options.scenario == "static" ? "dyn_person" : options.scenario, so);
  if (options.scenario == "static") {
    auto world = std::make_shared<sim::render::World>(sim::render::make_road_world(options.seed, {120.0, false}));
    scenario.world_options.floor_height_m = [world](double x, double y) {
      return world->scene.ground_height({x, y}).value_or(0.0);
    };
    scenario.world = world;
    scenario.name = "static";
  }
  const sim::render::Scene& scene = scenario.world->scene;
  sim::WorldOptions wo = scenario.world_options;
  wo.camera_rate_hz = options.depth_rate_hz;
  const sim::PlanarPose start = scenario.path.front();
  sim::World world(wo, start.x_m, start.y_m, start.yaw_rad);

  ClosedLoopResult res;
  res.scenario = options.scenario;
  res.seed = options.seed;
  sim::render::Rng rng(sim::render::hash_combine(options.seed, 0x4E41'5642ULL));
  res.start_delay_s = options.start_delay_s >= 0.0 ? options.start_delay_s : rng.uniform(0.0, options.max_start_delay_s);

  // Renderer at reduced resolution: the default camera scaled.
  sim::render::RenderOptions ro;
  const api::CameraIntrinsics full = sim::default_camera_intrinsics();
  const double sx = static_cast<double>(options.render_width) / full.width;
  const double sy = static_cast<double>(options.render_height) / full.height;
  ro.intrinsics = {options.render_width, options.render_height, full.fx * sx, full.fy * sy,
                   (full.cx + 0.5) * sx - 0.5, (full.cy + 0.5) * sy - 0.5, {}};
  ro.shading = false;
  ro.color_noise_levels = 0.0;
  ro.vignetting = 0.0;
  sim::render::Renderer renderer(ro);

  NavigatorOptions no = options.nav;
  const sim::DiffDriveOptions& robot = wo.robot;
  if (!options.keep_nav_options) {
    const double radius = 0.5 * std::hypot(robot.body_length_m, robot.body_width_m);
    no.planner.robot_radius_m = radius;
    no.local.robot_radius_m = radius;
    no.local.period_s = 1.0 / options.control_rate_hz;
    no.grid.origin_xy_m = {-10.0, -10.0};  // the road scenes: x in [-10, 70], y in [-10, 10]
    no.grid.width_cells = static_cast<int>(std::lround(80.0 / no.grid.resolution_m));
    no.grid.height_cells = static_cast<int>(std::lround(20.0 / no.grid.resolution_m));
    no.grid.pixel_stride = std::max(1, static_cast<int>(std::lround(4.0 * sx)));
  }
  auto navigator = create_navigator(no);

  // Pose sources.
  std::unique_ptr<slam::odometry::WheelOdometry> odometry;
  const api::Calibration calibration = world.calibration(ro.intrinsics);
  if (options.pose == PoseSource::kWheelOdometry) {
    auto oo = slam::odometry::WheelOdometryOptions::from_calibration(calibration);
    oo.keep_trajectory = false;
    odometry = std::make_unique<slam::odometry::WheelOdometry>(oo);
  }
  const Eigen::Isometry3d T_world_start = sim::planar_pose(start.x_m, start.y_m, start.yaw_rad);
  const Eigen::Isometry3d T_body_camera = wo.camera.T_body_camera();
  auto estimated_body = [&]() -> Eigen::Isometry3d {
    if (!odometry || odometry->trajectory().empty()) return odometry ? T_world_start : world.T_world_body();
    return T_world_start * to_isometry(odometry->trajectory().back());
  };

  struct PendingFrame {
    api::Time t;
    Eigen::Isometry3d T_world_camera;
  };
  std::vector<PendingFrame> pending;
  sim::WorldCallbacks cb;
  cb.on_camera = [&](api::Time t, const Eigen::Isometry3d& T) { pending.push_back({t, T}); };
  if (odometry) {
    cb.on_imu = [&](const api::ImuSample& s) { odometry->push(s); };
    cb.on_wheels = [&](const api::WheelSample& s) { odometry->push(s); };
  }
  world.set_callbacks(std::move(cb));

  double cmd_v = 0.0, cmd_w = 0.0;
  const double body_radius = 0.5 * std::hypot(robot.body_length_m, robot.body_width_m);
  res.min_clearance_m = std::numeric_limits<double>::infinity();
  res.min_dynamic_clearance_m = std::numeric_limits<double>::infinity();
  world.set_controller([&](double t_s, const sim::BodyState& body) -> Eigen::Vector2d {
    const api::Time t = world.stamp(t_s);
    const auto poly = body_polygon(body.x_m, body.y_m, body.yaw_rad, robot.body_length_m, robot.body_width_m);
    if (scene.collides(poly, t)) {
      if (!res.collided) res.first_collision_s = t_s;
      res.collided = true;
      res.min_clearance_m = 0.0;
    } else {
      const Vector2d c(body.x_m, body.y_m);
      for (const auto& fp : scene.footprints_at(t)) {
        // Cheap reject: the polygon's bounding box is farther than the current minimum.
        Eigen::AlignedBox2d box;
        for (const Vector2d& q : fp.polygon) box.extend(q);
        if (fp.dynamic) {
          res.min_dynamic_clearance_m = std::min(res.min_dynamic_clearance_m, polygon_gap(poly, fp.polygon));
          res.min_clearance_m = std::min(res.min_clearance_m, res.min_dynamic_clearance_m);
        } else if (box.exteriorDistance(c) - body_radius < res.min_clearance_m) {
          res.min_clearance_m = std::min(res.min_clearance_m, polygon_gap(poly, fp.polygon));
        }
      }
    }
    return world.robot().wheel_rates_for(cmd_v, cmd_w);
  });

  double straight = 0.0;
  Vector2d prev(start.x_m, start.y_m);
  for (const Goal& g : goals) {
    straight += (Vector2d(g.x_m, g.y_m) - prev).norm();
    prev = Vector2d(g.x_m, g.y_m);
  }
  const double limit = options.time_limit_s > 0.0 ? options.time_limit_s : res.start_delay_s + 30.0 + straight / 0.3;
  const double period = 1.0 / options.control_rate_hz;
  std::size_t next_goal = 0;
  bool goal_pending = false;
  double offset_sum = 0.0, initial_sum = 0.0;
  int offset_n = 0, initial_n = 0;
  std::vector<Vector2d> initial_plan;
  double t_first_goal = -1.0, t_end = -1.0;
  for (int k = 1;; ++k) {
    const double t_s = k * period;
    if (t_s > limit) break;
    world.advance_to(t_s);
    const api::Time now = world.stamp(t_s);
    // Depth frames due in this period.
    double tick_depth_ms = 0.0;
    int tick_obstacle_points = 0;
    double tick_depth_cpu_ms = 0.0;
    for (const PendingFrame& f : pending) {
      const Eigen::Isometry3d T_wc_true = f.T_world_camera;
      auto frame = renderer.render(scene, f.t,
                                   slam::geometry::SE3(slam::geometry::SO3::from_matrix(T_wc_true.linear()),
                                                       T_wc_true.translation()),
                                   sim::render::frame_seed(options.seed, static_cast<std::uint64_t>(res.frames)));
      ++res.frames;
      const Eigen::Isometry3d T_wc = odometry ? Eigen::Isometry3d(estimated_body() * T_body_camera) : T_wc_true;
      const auto t0 = std::chrono::steady_clock::now();
      const double c0 = thread_cpu_ms();
      tick_obstacle_points += navigator->update_depth(f.t, frame.depth, ro.intrinsics, T_wc).obstacle_points;
      res.depth_ms.push_back(seconds_since(t0));
      res.depth_cpu_ms.push_back(thread_cpu_ms() - c0);
      tick_depth_ms += res.depth_ms.back();
      tick_depth_cpu_ms += res.depth_cpu_ms.back();
    }
    pending.clear();
    navigator->update_pose(now, estimated_body(), true);

    if (!goal_pending && next_goal < goals.size() && t_s >= res.start_delay_s) {
      const SetGoalResult sg = navigator->set_goal(goals[next_goal]);
      if (!sg.accepted) {
        res.goals.push_back({goals[next_goal], api::GoalStatus::kAborted, "rejected: " + sg.reason, t_s});
        t_end = t_s;
        break;
      }
      if (t_first_goal < 0.0) t_first_goal = t_s;
      goal_pending = true;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ms();
    const StepResult r = navigator->step(now);
    res.step_ms.push_back(seconds_since(t0));
    res.step_cpu_ms.push_back(thread_cpu_ms() - c0);
    res.cycle_ms.push_back(tick_depth_ms + res.step_ms.back());
    res.cycle_cpu_ms.push_back(tick_depth_cpu_ms + res.step_cpu_ms.back());
    const Vector2d truth = world.T_world_body().translation().head<2>();
    res.driven.push_back(truth);
    TickTrace tr;
    tr.t_s = t_s;
    tr.x_m = truth.x();
    tr.y_m = truth.y();
    {
      const Eigen::Matrix3d R = world.T_world_body().linear();
      tr.yaw_rad = std::atan2(R(1, 0), R(0, 0));
    }
    tr.v_mps = r.v_mps;
    tr.omega_radps = r.omega_radps;
    tr.safe = r.safe;
    tr.planner_clearance_m = r.clearance_m;
    tr.obstacle_points = tick_obstacle_points;
    tr.replanned = r.replanned;
    tr.step_ms = res.step_ms.back();
    tr.step_cpu_ms = res.step_cpu_ms.back();
    if (options.grid_dump_time_s >= 0.0 && res.grid_dump.width == 0 && t_s >= options.grid_dump_time_s) {
      res.grid_dump = navigator->grid_snapshot();
    }
    for (const auto& o : navigator->tracked_obstacles()) tr.moving_tracks += o.moving;
    tr.path_offset_m = std::numeric_limits<double>::quiet_NaN();
    tr.dynamic_clearance_m = std::numeric_limits<double>::infinity();
    {
      const auto poly = body_polygon(tr.x_m, tr.y_m, tr.yaw_rad, robot.body_length_m, robot.body_width_m);
      for (const auto& fp : scene.footprints_at(now)) {
        if (fp.dynamic) tr.dynamic_clearance_m = std::min(tr.dynamic_clearance_m, polygon_gap(poly, fp.polygon));
      }
    }
    if (r.drive) {
      cmd_v = r.v_mps;
      cmd_w = r.omega_radps;
      const std::vector<Vector2d> plan = navigator->planned_path();
      if (initial_plan.empty()) initial_plan = plan;
      const double first = polyline_distance(initial_plan, truth);
      if (std::isfinite(first)) {
        initial_sum += first;
        ++initial_n;
      }
      const double off = polyline_distance(plan, truth);
      tr.path_offset_m = off;
      if (std::isfinite(off)) {
        offset_sum += off;
        ++offset_n;
        res.max_path_offset_m = std::max(res.max_path_offset_m, off);
      }
    } else {
      cmd_v = cmd_w = 0.0;
    }
    res.trace.push_back(tr);
    if (goal_pending && r.status.finished()) {
      res.goals.push_back({goals[next_goal], r.status.state, r.status.reason, t_s});
      goal_pending = false;
      initial_plan.clear();
      ++next_goal;
      if (r.status.state != api::GoalStatus::kSucceeded || next_goal == goals.size()) {
        t_end = t_s;
        break;
      }
    }
  }
  if (goal_pending) res.goals.push_back({goals[next_goal], api::GoalStatus::kAborted, "time limit", limit});
  res.reached = res.goals.size() == goals.size() &&
                std::all_of(res.goals.begin(), res.goals.end(),
                            [](const GoalOutcome& g) { return g.state == api::GoalStatus::kSucceeded; });
  res.time_s = (t_end >= 0.0 ? t_end : limit) - std::max(0.0, t_first_goal);
  res.mean_path_offset_m = offset_n > 0 ? offset_sum / offset_n : 0.0;
  res.mean_initial_plan_offset_m = initial_n > 0 ? initial_sum / initial_n : 0.0;
  res.pose_error_end_m = (estimated_body().translation() - world.T_world_body().translation()).head<2>().norm();
  return res;
}

}  // namespace nav
