#pragma once
/// @file
/// Moving obstacles from successive grids: the occupied cells around the robot are grouped into
/// 8-connected clusters; clusters larger than max_extent_m (walls, curbs, buildings: the grid
/// remembers them beyond the view, so they stay long) are static structure. Each remaining
/// cluster's centroid is associated with the nearest predicted track within gate_m and filtered
/// with an alpha-beta filter; a track old enough and faster than moving_speed_mps is "moving".

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "api/time.hpp"
#include "nav/local_planner.hpp"
#include "nav/occupancy_grid.hpp"

namespace nav {

struct TrackerOptions {
  double window_m = 8.0;           ///< clusters within this of the robot (m, square half-size)
  int min_cells = 3;               ///< smaller clusters are noise
  double max_extent_m = 5.0;       ///< larger clusters are static structure (m)
  double gate_m = 1.0;             ///< association gate around a track's prediction (m)
  double alpha = 0.5;              ///< position gain of the alpha-beta filter
  double beta = 0.2;               ///< velocity gain of the alpha-beta filter
  double max_speed_mps = 15.0;     ///< velocity estimates are clamped to this (m/s)
  double moving_speed_mps = 0.3;   ///< a track faster than this is moving (m/s)
  int min_updates = 3;             ///< ... once it has been associated this many times
  /// ... and when, on average, at least this fraction of its cells were confidently free floor
  /// within recent_free_s before (a walking person covers floor seen a moment ago; curbs,
  /// walls and parked cars do not).
  double min_fresh_fraction = 0.3;
  double recent_free_s = 2.0;      ///< (s)
  std::size_t max_moving = 8;      ///< at most this many moving tracks, nearest first
  double drop_after_s = 0.6;       ///< a track unseen this long is dropped (s)
};

struct TrackedObstacle {
  std::uint32_t id = 0;
  Eigen::Vector2d position_m = Eigen::Vector2d::Zero();    ///< filtered centroid (world xy)
  Eigen::Vector2d velocity_mps = Eigen::Vector2d::Zero();  ///< filtered velocity (world xy)
  double radius_m = 0.0;     ///< max distance of its cells from the centroid, plus half a cell
  int updates = 0;           ///< associations so far
  double fresh_fraction = 0.0;  ///< smoothed fraction of its cells recently free
  bool moving = false;
  api::Time last_seen;
};

class ObstacleTracker {
 public:
  explicit ObstacleTracker(const TrackerOptions& options) : options_(options) {}

  /// Clusters the grid around `centre_xy` and updates the tracks (call after each depth frame).
  void update(api::Time t, const OccupancyGrid& grid, const Eigen::Vector2d& centre_xy);
  void clear() { tracks_.clear(); }

  const std::vector<TrackedObstacle>& tracks() const { return tracks_; }
  /// The moving tracks as discs for the local planner, predicted forward to time t.
  std::vector<MovingObstacle> moving(api::Time t) const;
  /// The same, nearest to xy first, at most max_moving.
  std::vector<MovingObstacle> moving_near(api::Time t, const Eigen::Vector2d& xy) const;

 private:
  TrackerOptions options_;
  std::vector<TrackedObstacle> tracks_;
  std::optional<api::Time> last_t_;
  std::uint32_t next_id_ = 1;
  std::vector<std::int32_t> label_;  // scratch
};

}  // namespace nav
