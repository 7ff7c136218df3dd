#pragma once
/// @file
/// Euclidean distance from the cells of a window of the occupancy grid to the nearest occupied
/// cell (exact, Felzenszwalb & Huttenlocher's two-pass squared-distance transform). Planners
/// inflate obstacles and score clearance with it.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "nav/occupancy_grid.hpp"

namespace nav {

class DistanceField {
 public:
  /// Computes the field over `window` (cells, inclusive, clipped to the grid). Occupied cells
  /// outside the window are not seen: keep the window a few metres larger than the region whose
  /// distances matter. Distances are between cell centres (m) and capped at max_distance_m.
  void compute(const OccupancyGrid& grid, const Eigen::AlignedBox2i& window, double max_distance_m);

  /// Distance (m) at a cell; max_distance_m outside the window (or before compute()).
  double at(const Cell& c) const {
    if (c.x < x0_ || c.y < y0_ || c.x >= x0_ + w_ || c.y >= y0_ + h_) return max_m_;
    return dist_[static_cast<std::size_t>(c.y - y0_) * static_cast<std::size_t>(w_) +
                 static_cast<std::size_t>(c.x - x0_)];
  }
  /// Distance (m) at the cell containing world xy.
  double at(const Eigen::Vector2d& xy) const;

  /// The window actually computed (cells, inclusive); empty before compute().
  Eigen::AlignedBox2i window() const;
  double max_distance() const { return max_m_; }
  double resolution() const { return res_; }  ///< cell size (m)

 private:
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();
  double res_ = 0.05;
  int x0_ = 0, y0_ = 0, w_ = 0, h_ = 0;
  double max_m_ = 0.0;
  std::vector<float> dist_;
};

}  // namespace nav
