#include <gtest/gtest.h>

#include <cmath>

#include "nav/distance_field.hpp"
#include "nav/global_planner.hpp"

namespace nav {
namespace {

GridOptions grid_10m() {
  GridOptions o;
  o.origin_xy_m = {0.0, -5.0};
  o.width_cells = 200;
  o.height_cells = 200;
  return o;
}

void fill(OccupancyGrid& g, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) {
  for (double y = lo.y(); y <= hi.y() + 1e-9; y += 0.05 * 0.5) {
    for (double x = lo.x(); x <= hi.x() + 1e-9; x += 0.05 * 0.5) g.set_log_odds(g.cell_of({x, y}), 3.5f);
  }
}

// Optimal A* on length alone.
PlannerOptions shortest_only() {
  PlannerOptions o;
  o.cost_weight = 0.0;
  o.unknown_cost = 0.0;
  o.heuristic_weight = 1.0;
  return o;
}

TEST(DistanceField, MatchesBruteForce) {
  OccupancyGrid g(grid_10m());
  fill(g, {3.0, 0.0}, {3.0, 0.0});
  fill(g, {6.0, -2.0}, {6.5, -1.5});
  DistanceField f;
  f.compute(g, Eigen::AlignedBox2i(Eigen::Vector2i(0, 0), Eigen::Vector2i(199, 199)), 100.0);
  for (int y = 0; y < 200; y += 7) {
    for (int x = 0; x < 200; x += 5) {
      double best = 1e9;
      for (int yy = 0; yy < 200; ++yy)
        for (int xx = 0; xx < 200; ++xx)
          if (g.occupied({xx, yy})) best = std::min(best, 0.05 * std::hypot(xx - x, yy - y));
      ASSERT_NEAR(f.at(Cell{x, y}), best, 1e-4) << x << " " << y;
    }
  }
}

TEST(GlobalPlanner, ShortestPathAroundAWall) {
  OccupancyGrid g(grid_10m());
  fill(g, {5.0, -5.0}, {5.1, 3.0});  // a wall from the bottom edge up to y = 3
  GlobalPlanner planner(shortest_only());
  const Eigen::Vector2d start(2.0, 0.0), goal(8.0, 0.0);
  const PlanResult r = planner.plan(g, start, goal);
  ASSERT_TRUE(r.found) << r.reason;
  EXPECT_EQ(r.path.front(), start);
  EXPECT_EQ(r.path.back(), goal);
  // The taut string around the inflated wall end: it passes the corners of the wall's top at
  // the lethal distance (0.39 m); the length is at least the two straight legs to the top.
  const double lethal = planner.lethal_distance();
  const Eigen::Vector2d c1(5.0, 3.0 + lethal), c2(5.1, 3.0 + lethal);
  const double lower = (c1 - start).norm() + (c2 - c1).norm() + (goal - c2).norm();
  EXPECT_GT(r.length_m, lower - 0.1);
  EXPECT_LT(r.length_m, lower + 0.25);  // grid discretization
  // It goes over the wall's end and never through a lethal cell.
  double max_y = -1e9;
  DistanceField f;
  f.compute(g, Eigen::AlignedBox2i(Eigen::Vector2i(0, 0), Eigen::Vector2i(199, 199)), 100.0);
  for (std::size_t i = 1; i < r.path.size(); ++i) {
    for (double s = 0.0; s <= 1.0; s += 0.01) {
      const Eigen::Vector2d p = r.path[i - 1] + s * (r.path[i] - r.path[i - 1]);
      max_y = std::max(max_y, p.y());
      EXPECT_GE(f.at(p), lethal - 0.05 * std::sqrt(2.0)) << p.transpose();
    }
  }
  EXPECT_GT(max_y, 3.0 + lethal - 0.06);
  // The default weighted A* (with the shortcuts) is close to it.
  PlannerOptions weighted = shortest_only();
  weighted.heuristic_weight = PlannerOptions{}.heuristic_weight;
  const PlanResult w = GlobalPlanner(weighted).plan(g, start, goal);
  ASSERT_TRUE(w.found);
  EXPECT_LT(w.length_m, lower + 0.4);
  EXPECT_LE(w.expansions, r.expansions);
  // Without the wall the path is the straight line.
  OccupancyGrid empty(grid_10m());
  const PlanResult straight = planner.plan(empty, start, goal);
  ASSERT_TRUE(straight.found);
  EXPECT_NEAR(straight.length_m, 6.0, 1e-6);
}

TEST(GlobalPlanner, EnclosedGoalIsUnreachable) {
  OccupancyGrid g(grid_10m());
  // A closed square ring of walls around (8, 0), 2 m wide inside.
  fill(g, {7.0, -1.0}, {9.0, -1.0});
  fill(g, {7.0, 1.0}, {9.0, 1.0});
  fill(g, {7.0, -1.0}, {7.0, 1.0});
  fill(g, {9.0, -1.0}, {9.0, 1.0});
  GlobalPlanner planner(PlannerOptions{});
  const PlanResult r = planner.plan(g, {2.0, 0.0}, {8.0, 0.0});
  EXPECT_FALSE(r.found);
  EXPECT_NE(r.reason.find("no path"), std::string::npos) << r.reason;
  // Outside, lethal and non-finite goals give their own reasons.
  EXPECT_NE(planner.plan(g, {2.0, 0.0}, {20.0, 0.0}).reason.find("outside"), std::string::npos);
  EXPECT_NE(planner.plan(g, {2.0, 0.0}, {7.1, 0.5}).reason.find("radius"), std::string::npos);
  EXPECT_FALSE(planner.plan(g, {2.0, 0.0}, {std::nan(""), 0.0}).found);
}

TEST(GlobalPlanner, SoftCostKeepsAwayFromObstaclesWhereThereIsRoom) {
  OccupancyGrid g(grid_10m());
  fill(g, {4.0, -5.0}, {6.0, -0.6});  // a block whose top edge is 0.6 m below the straight line
  PlannerOptions o;
  o.unknown_cost = 0.0;
  GlobalPlanner planner(o);
  const PlanResult r = planner.plan(g, {1.0, 0.0}, {9.0, 0.0});
  ASSERT_TRUE(r.found) << r.reason;
  double min_y = 1e9, max_y = -1e9;
  for (const auto& p : r.path) min_y = std::min(min_y, p.y()), max_y = std::max(max_y, p.y());
  EXPECT_GT(min_y, -0.01);  // never toward the block
  EXPECT_GT(max_y, 0.2);    // but away from it, where the straight line passes 0.6 m from it
  const PlanResult shortest = GlobalPlanner(shortest_only()).plan(g, {1.0, 0.0}, {9.0, 0.0});
  ASSERT_TRUE(shortest.found);
  EXPECT_NEAR(shortest.length_m, 8.0, 1e-6);
}

TEST(PathUtilities, ResampleAndProject) {
  const std::vector<Eigen::Vector2d> path{{0, 0}, {1, 0}, {1, 1}};
  const auto dense = resample_path(path, 0.1);
  EXPECT_EQ(dense.front(), path.front());
  EXPECT_LT((dense.back() - path.back()).norm(), 1e-9);
  EXPECT_NEAR(path_length(dense), 2.0, 1e-9);
  for (std::size_t i = 1; i < dense.size(); ++i) EXPECT_LE((dense[i] - dense[i - 1]).norm(), 0.1 + 1e-9);
  const PathProjection p = project_on_path(path, {1.2, 0.5});
  EXPECT_EQ(p.segment, 1u);
  EXPECT_NEAR(p.distance_m, 0.2, 1e-12);
  EXPECT_NEAR(p.arc_m, 1.5, 1e-12);
}

}  // namespace
}  // namespace nav
