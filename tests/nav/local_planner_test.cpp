#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "nav/distance_field.hpp"
#include "nav/local_planner.hpp"

namespace nav {
namespace {

GridOptions grid_opts() {
  GridOptions o;
  o.origin_xy_m = {-5.0, -5.0};
  o.width_cells = 200;
  o.height_cells = 200;
  return o;
}

void fill(OccupancyGrid& g, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) {
  for (double y = lo.y(); y <= hi.y() + 1e-9; y += 0.025) {
    for (double x = lo.x(); x <= hi.x() + 1e-9; x += 0.025) g.set_log_odds(g.cell_of({x, y}), 3.5f);
  }
}

DistanceField field_of(const OccupancyGrid& g) {
  DistanceField f;
  f.compute(g, Eigen::AlignedBox2i(Eigen::Vector2i(0, 0), Eigen::Vector2i(g.width() - 1, g.height() - 1)), 10.0);
  return f;
}

std::vector<Eigen::Vector2d> straight_path(double y = 0.0) {
  std::vector<Eigen::Vector2d> p;
  for (double x = -4.0; x <= 4.0 + 1e-9; x += 0.1) p.emplace_back(x, y);
  return p;
}

std::size_t nearest(const std::vector<Eigen::Vector2d>& path, const Eigen::Vector2d& p) {
  std::size_t best = 0;
  for (std::size_t i = 0; i < path.size(); ++i)
    if ((path[i] - p).norm() < (path[best] - p).norm()) best = i;
  return best > 0 ? best - 1 : 0;
}

// The minimum clearance of a constant (v, omega) over the horizon, integrated independently.
double rollout_clearance(const LocalPlanner& lp, const DistanceField& f, const LocalState& s, double v, double w,
                         const std::vector<MovingObstacle>& moving = {}) {
  double x = s.x_m, y = s.y_m, th = s.yaw_rad, c = 1e9;
  const double dt = 0.01;
  for (double t = dt; t <= lp.options().horizon_s + 1e-9; t += dt) {
    x += v * dt * std::cos(th + 0.5 * w * dt);
    y += v * dt * std::sin(th + 0.5 * w * dt);
    th += w * dt;
    c = std::min(c, lp.static_clearance(f, {x, y}, 0.05));
    for (const auto& m : moving) {
      c = std::min(c, (Eigen::Vector2d(x, y) - m.position_m - m.velocity_mps * t).norm() - lp.options().robot_radius_m -
                          m.radius_m);
    }
  }
  return c;
}

TEST(LocalPlanner, NeverChoosesACommandIntoAnObstacleWithinItsHorizon) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  LocalPlanner lp(LocalPlannerOptions{});
  int safe = 0, unsafe = 0;
  for (int trial = 0; trial < 60; ++trial) {
    OccupancyGrid g(grid_opts());
    for (int k = 0; k < 6; ++k) {  // random boxes ahead of the start
      const Eigen::Vector2d c(0.5 + 3.0 * u(rng), -2.0 + 4.0 * u(rng));
      const Eigen::Vector2d half(0.1 + 0.4 * u(rng), 0.1 + 0.4 * u(rng));
      fill(g, c - half, c + half);
    }
    const DistanceField f = field_of(g);
    LocalState s{-1.0, -0.5 + u(rng), -0.5 + u(rng), 0.8 * u(rng), -0.5 + u(rng)};
    const auto path = straight_path();
    for (int step = 0; step < 40; ++step) {
      if (lp.static_clearance(f, {s.x_m, s.y_m}, 0.05) < lp.options().safety_margin_m) break;
      const LocalCommand cmd = lp.choose(s, path, nearest(path, {s.x_m, s.y_m}), 10.0, f, {});
      if (cmd.safe) {
        ++safe;
        // No contact within the horizon, and the margin kept up to the rollouts' sampling (the
        // chooser checks every 0.05 s; this check every 0.01 s).
        EXPECT_GE(rollout_clearance(lp, f, s, cmd.v_mps, cmd.omega_radps), 0.5 * lp.options().safety_margin_m)
            << "trial " << trial << " step " << step;
      } else {
        ++unsafe;
        EXPECT_LE(cmd.v_mps, s.v_mps);  // braking
      }
      // Within the dynamic window.
      EXPECT_LE(cmd.v_mps - s.v_mps, lp.options().max_accel_mps2 * 0.1 + 1e-9);
      EXPECT_LE(s.v_mps - cmd.v_mps, lp.options().max_decel_mps2 * 0.1 + 1e-9);
      EXPECT_LE(std::abs(cmd.omega_radps - s.omega_radps), lp.options().max_yaw_accel_radps2 * 0.1 + 1e-9);
      const double th = s.yaw_rad + 0.5 * cmd.omega_radps * 0.1;
      s = {s.x_m + cmd.v_mps * 0.1 * std::cos(th), s.y_m + cmd.v_mps * 0.1 * std::sin(th),
           s.yaw_rad + cmd.omega_radps * 0.1, cmd.v_mps, cmd.omega_radps};
    }
  }
  EXPECT_GT(safe, 500);  // the test did exercise the chooser
}

TEST(LocalPlanner, BrakesWhenNoSafeCommandExistsAndStopsBoxedIn) {
  OccupancyGrid g(grid_opts());
  // A box 0.7 m around the robot on every side.
  fill(g, {0.7, -1.0}, {0.8, 1.0});
  fill(g, {-0.8, -1.0}, {-0.7, 1.0});
  fill(g, {-0.8, 0.7}, {0.8, 0.8});
  fill(g, {-0.8, -0.8}, {0.8, -0.7});
  const DistanceField f = field_of(g);
  LocalPlanner lp(LocalPlannerOptions{});
  LocalState s{0.0, 0.0, 0.0, 0.6, 0.0};
  const auto path = straight_path();
  const LocalCommand first = lp.choose(s, path, nearest(path, {0, 0}), 10.0, f, {});
  EXPECT_FALSE(first.safe);
  EXPECT_NEAR(first.v_mps, 0.6 - lp.options().max_decel_mps2 * 0.1, 1e-9);
  for (int step = 0; step < 60; ++step) {
    const LocalCommand cmd = lp.choose(s, path, nearest(path, {s.x_m, s.y_m}), 10.0, f, {});
    const double th = s.yaw_rad + 0.5 * cmd.omega_radps * 0.1;
    s = {s.x_m + cmd.v_mps * 0.1 * std::cos(th), s.y_m + cmd.v_mps * 0.1 * std::sin(th),
         s.yaw_rad + cmd.omega_radps * 0.1, cmd.v_mps, cmd.omega_radps};
    EXPECT_GT(lp.static_clearance(f, {s.x_m, s.y_m}, 0.05), 0.0);
  }
  EXPECT_NEAR(s.v_mps, 0.0, 1e-9);  // it stopped, and stays stopped
}

TEST(LocalPlanner, SlowsNearObstaclesAndRunsFullSpeedInTheOpen) {
  LocalPlanner lp(LocalPlannerOptions{});
  auto top_speed = [&](const OccupancyGrid& g) {
    const DistanceField f = field_of(g);
    const auto path = straight_path();
    LocalState s{-3.5, 0.0, 0.0, 0.0, 0.0};
    double vmax = 0.0;
    for (int step = 0; step < 40; ++step) {
      const LocalCommand cmd = lp.choose(s, path, nearest(path, {s.x_m, s.y_m}), 10.0, f, {});
      const double th = s.yaw_rad + 0.5 * cmd.omega_radps * 0.1;
      s = {s.x_m + cmd.v_mps * 0.1 * std::cos(th), s.y_m + cmd.v_mps * 0.1 * std::sin(th),
           s.yaw_rad + cmd.omega_radps * 0.1, cmd.v_mps, cmd.omega_radps};
      vmax = std::max(vmax, s.v_mps);
    }
    return vmax;
  };
  OccupancyGrid open(grid_opts());
  EXPECT_NEAR(top_speed(open), lp.options().max_speed_mps, 1e-9);
  OccupancyGrid corridor(grid_opts());  // walls 0.6 m either side: clearance ~0.24 m
  fill(corridor, {-5.0, 0.6}, {5.0, 0.7});
  fill(corridor, {-5.0, -0.7}, {5.0, -0.6});
  const double v = top_speed(corridor);
  EXPECT_GT(v, 0.1);
  EXPECT_LT(v, 0.5 * lp.options().max_speed_mps);
}

TEST(LocalPlanner, KeepsAwayFromTheMovingObstaclesPrediction) {
  OccupancyGrid g(grid_opts());
  const DistanceField f = field_of(g);
  LocalPlanner lp(LocalPlannerOptions{});
  // A person 4 m ahead, 0.5 m to the right, walking toward the robot at 1 m/s: straight on at
  // full speed the discs touch 2 s from now; bending left keeps them apart.
  const std::vector<MovingObstacle> person{{{4.0, -0.5}, {-1.0, 0.0}, 0.3}};
  LocalState s{0.0, 0.0, 0.0, 0.8, 0.0};
  const auto path = straight_path();
  ASSERT_LT(rollout_clearance(lp, f, s, 0.8, 0.0, person), lp.options().safety_margin_m);
  const LocalCommand cmd = lp.choose(s, path, nearest(path, {0, 0}), 10.0, f, person);
  ASSERT_TRUE(cmd.safe);
  EXPECT_GE(rollout_clearance(lp, f, s, cmd.v_mps, cmd.omega_radps, person), 0.5 * lp.options().safety_margin_m);
  EXPECT_GT(cmd.omega_radps, 0.0);  // away from the person
  // Without the person it keeps straight on the path.
  const LocalCommand alone = lp.choose(s, path, nearest(path, {0, 0}), 10.0, f, {});
  EXPECT_NEAR(alone.omega_radps, 0.0, 0.02);
}

}  // namespace
}  // namespace nav
