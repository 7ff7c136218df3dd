#pragma once
/// @file
/// Global path planning: A* over the 8-connected occupancy grid, obstacles inflated by the
/// robot's radius (a cell is lethal when the distance from its centre to an occupied cell's
/// centre is below robot_radius_m + safety_margin_m), a soft cost that keeps the path away from
/// obstacles where there is room, a small extra cost for unknown cells (they are planned through
/// optimistically), and optional soft discs (the predicted positions of moving obstacles). The
/// cell path is then shortened by line-of-sight shortcuts that never cross a lethal cell nor a
/// cell costlier than the stretch they replace.

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "nav/distance_field.hpp"
#include "nav/occupancy_grid.hpp"

namespace nav {

struct PlannerOptions {
  /// Radius of a disc that covers the robot's footprint (m). Default: the simulated platform's
  /// 0.46 x 0.48 m body (sim/include/sim/diff_drive.hpp): half its diagonal, 0.332 m, rounded up.
  double robot_radius_m = 0.34;
  double safety_margin_m = 0.05;   ///< added to the radius for lethal cells (m) (default 0.05)
  /// Beyond the lethal distance the cost falls linearly to 0 over this distance (m) (default 1.0).
  double cost_distance_m = 1.0;
  double cost_weight = 2.0;        ///< cost per metre at the lethal boundary (x path length)
  double unknown_cost = 0.1;       ///< extra cost per metre through unknown cells
  double soft_disc_cost = 4.0;     ///< extra cost per metre inside a soft disc
  double window_margin_m = 3.0;    ///< search window: bbox(start, goal) plus this (m)
  int max_expansions = 2'000'000;  ///< give up after this many cell expansions
  /// Weight on the A* heuristic (1: optimal A*; > 1: weighted A*, paths at most this factor
  /// costlier, far fewer expansions when the soft cost makes the heuristic loose). The line-of-
  /// sight shortcuts afterwards take out most of the difference. (default 1.5)
  double heuristic_weight = 1.5;
};

/// A circular region to avoid softly (a moving obstacle's predicted position).
struct SoftDisc {
  Eigen::Vector2d centre_m = Eigen::Vector2d::Zero();
  double radius_m = 0.0;
};

struct PlanResult {
  bool found = false;
  std::string reason;                 ///< why not found (empty when found)
  std::vector<Eigen::Vector2d> path;  ///< world xy (m), start first, goal last
  double length_m = 0.0;              ///< polyline length (m)
  int expansions = 0;                 ///< cells expanded
  bool start_in_collision = false;    ///< the start was lethal: the path first escapes it
};

class GlobalPlanner {
 public:
  explicit GlobalPlanner(const PlannerOptions& options) : options_(options) {}

  /// Plans from start to goal (world xy) on `grid`. Searches a window around the two points
  /// first and, if that finds nothing, the whole grid part that has been observed (plus the
  /// margin). Not found: goal or start off the grid, goal lethal, no path, or too many
  /// expansions; `reason` says which.
  PlanResult plan(const OccupancyGrid& grid, const Eigen::Vector2d& start,
                  const Eigen::Vector2d& goal, std::span<const SoftDisc> soft = {}) const;

  /// Distance (m) below which a cell centre is lethal: robot radius + safety margin.
  double lethal_distance() const { return options_.robot_radius_m + options_.safety_margin_m; }
  const PlannerOptions& options() const { return options_; }

 private:
  PlanResult plan_in(const OccupancyGrid& grid, const Eigen::AlignedBox2i& window,
                     const Eigen::Vector2d& start, const Eigen::Vector2d& goal,
                     std::span<const SoftDisc> soft) const;
  PlannerOptions options_;
};

/// Length (m) of a polyline.
double path_length(std::span<const Eigen::Vector2d> path);

/// The polyline resampled at `spacing_m` (first and last point kept).
std::vector<Eigen::Vector2d> resample_path(std::span<const Eigen::Vector2d> path, double spacing_m);

/// Closest point of a polyline to p, searched over segments [first, last) (clipped).
struct PathProjection {
  std::size_t segment = 0;   ///< segment index i (points i, i + 1)
  double t = 0.0;            ///< position on the segment, 0..1
  double distance_m = 0.0;   ///< |p - closest point|
  double arc_m = 0.0;        ///< arc length from the path's start to the closest point
};
PathProjection project_on_path(std::span<const Eigen::Vector2d> path, const Eigen::Vector2d& p,
                               std::size_t first = 0, std::size_t last = static_cast<std::size_t>(-1));

}  // namespace nav
