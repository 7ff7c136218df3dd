#pragma once
/// @file
/// A 2D log-odds occupancy grid over the floor, built from depth images and the camera pose.
///
/// Each depth pixel (every `pixel_stride`-th in both directions) is back-projected to a world
/// point and classified by its height above the floor plane: below `min_obstacle_height_m` it is
/// floor (its cell is free), between the two heights an obstacle (its cell occupied), above
/// `max_obstacle_height_m` an overhang (ignored). Free space is ray-cast in 2D along the part of
/// each ray that runs below `clear_height_m` (and within range): a ray passing higher over a cell
/// says nothing about a low obstacle there. One ray per distinct end cell and frame; a cell gets
/// at most one update per frame, a hit winning over a miss. Cells in the camera's view wedge that no ray touched decay toward "unknown" with
/// `decay_in_view_tau_s`, so an obstacle that moved away clears even where no ray reaches the
/// floor behind it; cells out of view keep their value (or decay slowly with
/// `decay_memory_tau_s`).
///
/// World frame: z up. Cell (ix, iy) covers [origin + ix res, origin + (ix+1) res) in x (and the
/// same in y); cells are stored row-major with iy the row.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "api/time.hpp"

namespace nav {

struct GridOptions {
  double resolution_m = 0.05;                          ///< cell size (m) (default 0.05)
  Eigen::Vector2d origin_xy_m = Eigen::Vector2d(-30.0, -30.0);  ///< world xy of cell (0, 0)'s corner
  int width_cells = 1200;                              ///< cells along x (default 60 m)
  int height_cells = 1200;                             ///< cells along y (default 60 m)
  /// Floor plane in the world: height above the floor of p = n . p + d with (n, d) = this and n a
  /// unit vector (default z = 0: the simulator's floor).
  Eigen::Vector4d floor_plane = Eigen::Vector4d(0.0, 0.0, 1.0, 0.0);
  double min_obstacle_height_m = 0.08;  ///< points lower are floor (m) (default 0.08)
  /// Points higher are overhangs, not obstacles (m): the robot's 0.61 m plus a margin.
  double max_obstacle_height_m = 0.75;
  /// Rays clear cells only where they run below this height (m) (default 0.3).
  double clear_height_m = 0.3;
  double min_range_m = 0.2;   ///< depth below this is ignored (m) (default 0.2)
  double max_range_m = 6.0;   ///< horizontal range used for marking and clearing (m) (default 6)
  int pixel_stride = 4;       ///< use every n-th pixel in u and v (default 4)
  /// Added to a cell per frame with a hit in it; a hit first lifts a free cell (l < 0) to 0, so
  /// one frame marks a moving obstacle that walks onto floor seen free a moment ago (otherwise
  /// it would take 4 frames, and a walking person is gone from the cell by then).
  double log_odds_hit = 0.85;
  double log_odds_miss = -0.4;  ///< added to a cell per frame with a ray through it
  double log_odds_min = -2.0;   ///< clamp
  double log_odds_max = 3.5;    ///< clamp
  double occupied_log_odds = 0.6;   ///< a cell is occupied above this (p > 0.65): one hit
  double unknown_log_odds = 0.2;    ///< |l| below this exports as unknown (-1)
  /// A cell is confidently free at or below this; the time it last was is kept per cell
  /// (last_free_time), the cue by which ObstacleTracker tells what moved onto free floor.
  double confident_free_log_odds = -1.0;
  /// A hit on a cell that was confidently free within this time (s) marks it transient: what
  /// walked onto free floor. Transient cells decay with transient_tau_s wherever they are, in
  /// view or not, so a person's trail does not stay behind as a wall (default 2 s).
  double transient_after_free_s = 2.0;
  double transient_tau_s = 0.7;     ///< (s); 0 disables the transient class
  /// Time constant (s) with which cells in the view wedge that no ray touched decay to unknown
  /// (default 1.0 s). 0 disables.
  double decay_in_view_tau_s = 1.0;
  /// Time constant (s) of the decay of every other cell (memory); 0 (default) keeps them.
  double decay_memory_tau_s = 0.0;
};

/// The grid as the dashboard draws it (`GET /map`): occupancy 0..100, -1 unknown, row-major
/// with row 0 at the lowest y (ROS nav_msgs/OccupancyGrid convention).
struct GridSnapshot {
  double origin_x_m = 0.0;   ///< world x of the corner of cell (0, 0) (m)
  double origin_y_m = 0.0;   ///< world y of the corner of cell (0, 0) (m)
  double resolution_m = 0.05;  ///< cell size (m)
  int width = 0;             ///< cells along x
  int height = 0;            ///< cells along y
  std::vector<std::int8_t> cells;  ///< width * height values, index = iy * width + ix
  std::uint64_t version = 0;  ///< increases with every depth frame integrated
};

/// What one depth frame did to the grid.
struct GridUpdateStats {
  int points_used = 0;      ///< pixels with a valid depth in range
  int obstacle_points = 0;  ///< of which in the obstacle height band
  int rays_cast = 0;        ///< distinct end cells ray-cast
  bool rejected = false;    ///< the frame was unusable (see reason)
  const char* reason = "";  ///< why it was rejected (static string)
};

/// Integer cell coordinates.
struct Cell {
  int x = 0;
  int y = 0;
  bool operator==(const Cell&) const = default;
};

class OccupancyGrid {
 public:
  /// Throws std::invalid_argument for a non-positive size or resolution or an invalid plane.
  explicit OccupancyGrid(const GridOptions& options);

  /// Integrates one depth image (PixelFormat::kDepthU16 with its depth_scale, or kDepthF32 in
  /// metres) seen with pinhole `intrinsics` (distortion ignored: give undistorted depth) from
  /// T_world_camera (camera: x right, y down, z forward) at time t. A frame with a wrong format,
  /// a size that differs from the intrinsics or a non-finite pose is rejected (stats say why) and
  /// leaves the grid unchanged.
  GridUpdateStats integrate_depth(api::Time t, const api::Image& depth,
                                  const api::CameraIntrinsics& intrinsics,
                                  const Eigen::Isometry3d& T_world_camera);

  /// Clears everything to unknown.
  void clear();

  /// Moves what the grid holds by a rigid motion of the floor plane: the cell at world xy p
  /// afterwards holds what was at T_new_old^-1 p (nearest cell), log-odds, last-free time and
  /// transient mark alike. For a loop correction, which re-expresses the world the poses are
  /// given in: what was mapped stays where the corrected poses will see it. What moves off the
  /// grid is dropped; cells nothing maps onto become unknown. A non-finite motion is ignored
  /// (returns false).
  bool transform(const Eigen::Isometry2d& T_new_old);

  const GridOptions& options() const { return options_; }
  int width() const { return options_.width_cells; }
  int height() const { return options_.height_cells; }
  double resolution() const { return options_.resolution_m; }
  std::uint64_t version() const { return version_; }

  bool inside(const Cell& c) const {
    return c.x >= 0 && c.y >= 0 && c.x < options_.width_cells && c.y < options_.height_cells;
  }
  /// The cell containing world xy (may be outside the grid).
  Cell cell_of(const Eigen::Vector2d& xy) const;
  /// World xy of a cell's centre.
  Eigen::Vector2d centre_of(const Cell& c) const;
  /// Whether world xy lies on the grid.
  bool contains(const Eigen::Vector2d& xy) const { return inside(cell_of(xy)); }

  /// Log-odds of a cell (0 outside the grid).
  /// Whether the cell is transient (became occupied on floor that was free a moment ago).
  bool transient(const Cell& c) const { return inside(c) && transient_[index(c)] != 0; }
  float log_odds(const Cell& c) const {
    return inside(c) ? cells_[index(c)] : 0.0f;
  }
  /// Sets a cell's log-odds directly (tests, static maps); clamped.
  void set_log_odds(const Cell& c, float value);
  bool occupied(const Cell& c) const { return log_odds(c) > options_.occupied_log_odds; }
  bool known(const Cell& c) const { return std::abs(log_odds(c)) >= options_.unknown_log_odds; }
  /// Time (s, api::Time::seconds) at which the cell was last confidently free; -inf if never.
  double last_free_time(const Cell& c) const {
    return inside(c) ? last_free_s_[index(c)] : -std::numeric_limits<double>::infinity();
  }

  /// Bounding box (cells, inclusive) of every known cell; nullopt when none is known.
  std::optional<Eigen::AlignedBox2i> known_bounds() const;

  /// The export for the dashboard; `crop_to_known` trims it to known_bounds() (plus one cell),
  /// which keeps GET /map small while only part of a large grid has been seen.
  GridSnapshot snapshot(bool crop_to_known = true) const;

 private:
  std::size_t index(const Cell& c) const {
    return static_cast<std::size_t>(c.y) * static_cast<std::size_t>(options_.width_cells) +
           static_cast<std::size_t>(c.x);
  }
  void add(std::size_t i, float delta);
  void miss(const Cell& c);
  void cast_free(const Eigen::Vector2d& from, const Eigen::Vector2d& to, bool include_end);
  void decay(double dt_s, const Eigen::Vector2d& eye_xy, const Eigen::Vector2d& view_dir,
             double half_fov_rad, double near_m);

  GridOptions options_;
  std::vector<float> cells_;            // log-odds
  std::vector<std::uint32_t> seen_;     // frame number that last touched the cell
  std::vector<std::uint32_t> end_mark_; // frame number of the last ray end in the cell
  std::vector<std::uint32_t> hit_mark_; // frame number of the last hit in the cell
  std::vector<double> last_free_s_;     // last time the cell was confidently free (s)
  std::vector<std::uint8_t> transient_; // 1: occupied after being free floor (see options)
  std::vector<std::size_t> transient_list_;  // cells with transient_ set (may hold stale ones)
  double frame_time_s_ = 0.0;           // time of the frame being integrated
  std::uint32_t frame_ = 0;
  std::uint64_t version_ = 0;
  std::optional<api::Time> last_t_;
  // Touched bounds, to crop snapshots and loops cheaply (cells, inclusive).
  int touched_min_x_ = 0, touched_min_y_ = 0, touched_max_x_ = -1, touched_max_y_ = -1;
};

}  // namespace nav
