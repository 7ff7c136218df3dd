#pragma once
/// @file
/// Top-down map of a scene for previews and contact sheets: floors in their mean texture colour,
/// obstacle footprints filled dark, moving obstacles in red. The caller draws paths on it with
/// MapView::to_pixel.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "api/samples.hpp"
#include "api/time.hpp"
#include "sim/render/scene.hpp"

namespace sim::render {

/// The world -> pixel mapping of a top-down map: x to the right, y up (north up).
struct MapView {
  Eigen::Vector2d min_xy = Eigen::Vector2d::Zero();  ///< world xy at the bottom-left corner (m)
  double px_per_m = 20.0;                            ///< scale (pixels per metre)
  int width = 0;                                     ///< (px)
  int height = 0;                                    ///< (px)

  /// A view covering `area` plus `margin_m` on each side at `px_per_m`.
  static MapView fit(const Eigen::AlignedBox2d& area, double px_per_m, double margin_m = 1.0);
  /// Pixel (column, row) of a world point; row 0 is the top (max y).
  Eigen::Vector2d to_pixel(const Eigen::Vector2d& xy) const {
    return {(xy.x() - min_xy.x()) * px_per_m, height - (xy.y() - min_xy.y()) * px_per_m};
  }
  /// World xy of a pixel position.
  Eigen::Vector2d to_world(const Eigen::Vector2d& px) const {
    return {min_xy.x() + px.x() / px_per_m, min_xy.y() + (height - px.y()) / px_per_m};
  }
};

/// Draws the scene at time t seen from above (PixelFormat::kRgb8, view.width x view.height).
/// Throws std::invalid_argument for an empty view or one larger than 8192 px.
api::Image top_down_map(const Scene& scene, api::Time t, const MapView& view);

}  // namespace sim::render
