#include "nav/occupancy_grid.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

namespace nav {
namespace {

bool finite(const Eigen::Isometry3d& T) { return T.matrix().allFinite(); }

// One back-projected depth pixel, reduced to what the 2D update needs.
struct Ray {
  Eigen::Vector2d begin_xy;  // where free space begins (world xy)
  Eigen::Vector2d end_xy;    // where it ends
  bool include_end;          // the end cell itself is free
};

}  // namespace

OccupancyGrid::OccupancyGrid(const GridOptions& options) : options_(options) {
  if (!(options_.resolution_m > 0.0) || options_.width_cells <= 0 || options_.height_cells <= 0) {
    throw std::invalid_argument("nav::OccupancyGrid: resolution and size must be positive");
  }
  if (static_cast<double>(options_.width_cells) * options_.height_cells > 64e6) {
    throw std::invalid_argument("nav::OccupancyGrid: more than 64 M cells");
  }
  const Eigen::Vector3d n = options_.floor_plane.head<3>();
  if (!options_.floor_plane.allFinite() || std::abs(n.norm() - 1.0) > 1e-6) {
    throw std::invalid_argument("nav::OccupancyGrid: floor_plane normal must be a unit vector");
  }
  if (!(options_.max_obstacle_height_m > options_.min_obstacle_height_m)) {
    throw std::invalid_argument("nav::OccupancyGrid: max_obstacle_height_m <= min_obstacle_height_m");
  }
  if (options_.pixel_stride < 1) options_.pixel_stride = 1;
  const std::size_t n_cells =
      static_cast<std::size_t>(options_.width_cells) * static_cast<std::size_t>(options_.height_cells);
  cells_.assign(n_cells, 0.0f);
  seen_.assign(n_cells, 0);
  end_mark_.assign(n_cells, 0);
  hit_mark_.assign(n_cells, 0);
  last_free_s_.assign(n_cells, -std::numeric_limits<double>::infinity());
  transient_.assign(n_cells, 0);
}

void OccupancyGrid::clear() {
  std::fill(cells_.begin(), cells_.end(), 0.0f);
  std::fill(transient_.begin(), transient_.end(), 0);
  transient_list_.clear();
  touched_min_x_ = touched_min_y_ = 0;
  touched_max_x_ = touched_max_y_ = -1;
  ++version_;
}

bool OccupancyGrid::transform(const Eigen::Isometry2d& T_new_old) {
  if (!T_new_old.matrix().allFinite()) return false;
  ++version_;
  if (touched_max_x_ < touched_min_x_) return true;  // nothing mapped
  const int x0 = touched_min_x_, x1 = touched_max_x_, y0 = touched_min_y_, y1 = touched_max_y_;
  // The old contents of the touched box; the grid outside it is unknown already.
  const int bw = x1 - x0 + 1, bh = y1 - y0 + 1;
  std::vector<float> old_cells(static_cast<std::size_t>(bw) * bh);
  std::vector<double> old_free(old_cells.size());
  std::vector<std::uint8_t> old_transient(old_cells.size());
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const std::size_t i = index({x, y});
      const std::size_t j = static_cast<std::size_t>(y - y0) * bw + static_cast<std::size_t>(x - x0);
      old_cells[j] = cells_[i];
      old_free[j] = last_free_s_[i];
      old_transient[j] = transient_[i];
      cells_[i] = 0.0f;
      last_free_s_[i] = -std::numeric_limits<double>::infinity();
      transient_[i] = 0;
    }
  }
  transient_list_.clear();
  // The box the old one lands on (its four corners moved), on the grid.
  const Eigen::Vector2d half = Eigen::Vector2d::Constant(0.5 * options_.resolution_m);
  const Eigen::Vector2d lo_xy = centre_of({x0, y0}) - half, hi_xy = centre_of({x1, y1}) + half;
  Eigen::AlignedBox2d moved;
  for (const Eigen::Vector2d& corner : {lo_xy, Eigen::Vector2d(hi_xy.x(), lo_xy.y()),
                                        Eigen::Vector2d(lo_xy.x(), hi_xy.y()), hi_xy}) {
    moved.extend(T_new_old * corner);
  }
  const Cell lo = cell_of(moved.min()), hi = cell_of(moved.max());
  const int nx0 = std::max(lo.x, 0), ny0 = std::max(lo.y, 0);
  const int nx1 = std::min(hi.x, width() - 1), ny1 = std::min(hi.y, height() - 1);
  touched_min_x_ = touched_min_y_ = 0;
  touched_max_x_ = touched_max_y_ = -1;
  const Eigen::Isometry2d T_old_new = T_new_old.inverse();
  for (int y = ny0; y <= ny1; ++y) {
    for (int x = nx0; x <= nx1; ++x) {
      const Cell src = cell_of(T_old_new * centre_of({x, y}));
      if (src.x < x0 || src.x > x1 || src.y < y0 || src.y > y1) continue;
      const std::size_t j = static_cast<std::size_t>(src.y - y0) * bw + static_cast<std::size_t>(src.x - x0);
      if (old_cells[j] == 0.0f && !std::isfinite(old_free[j])) continue;  // never touched
      const std::size_t i = index({x, y});
      add(i, old_cells[j]);  // from 0: the old value, and the touched bounds follow
      last_free_s_[i] = old_free[j];
      if (old_transient[j]) {
        transient_[i] = 1;
        transient_list_.push_back(i);
      }
    }
  }
  return true;
}

Cell OccupancyGrid::cell_of(const Eigen::Vector2d& xy) const {
  const Eigen::Vector2d q = (xy - options_.origin_xy_m) / options_.resolution_m;
  // Clamp before the cast: a far or non-finite point must not overflow int.
  const double bx = std::clamp(std::floor(q.x()), -1e8, 1e8), by = std::clamp(std::floor(q.y()), -1e8, 1e8);
  if (!std::isfinite(q.x()) || !std::isfinite(q.y())) return {-1, -1};
  return {static_cast<int>(bx), static_cast<int>(by)};
}

Eigen::Vector2d OccupancyGrid::centre_of(const Cell& c) const {
  return options_.origin_xy_m + options_.resolution_m * Eigen::Vector2d(c.x + 0.5, c.y + 0.5);
}

void OccupancyGrid::add(std::size_t i, float delta) {
  cells_[i] = std::clamp(cells_[i] + delta, static_cast<float>(options_.log_odds_min),
                         static_cast<float>(options_.log_odds_max));
  const int x = static_cast<int>(i % static_cast<std::size_t>(options_.width_cells));
  const int y = static_cast<int>(i / static_cast<std::size_t>(options_.width_cells));
  if (touched_max_x_ < touched_min_x_) {
    touched_min_x_ = touched_max_x_ = x;
    touched_min_y_ = touched_max_y_ = y;
  } else {
    touched_min_x_ = std::min(touched_min_x_, x);
    touched_max_x_ = std::max(touched_max_x_, x);
    touched_min_y_ = std::min(touched_min_y_, y);
    touched_max_y_ = std::max(touched_max_y_, y);
  }
}

void OccupancyGrid::set_log_odds(const Cell& c, float value) {
  if (!inside(c)) return;
  const std::size_t i = index(c);
  cells_[i] = 0.0f;
  add(i, value);
  ++version_;
}

void OccupancyGrid::miss(const Cell& c) {
  if (!inside(c)) return;
  const std::size_t i = index(c);
  if (hit_mark_[i] == frame_ || seen_[i] == frame_) return;  // at most one update per frame
  seen_[i] = frame_;
  add(i, static_cast<float>(options_.log_odds_miss));
  if (cells_[i] <= options_.confident_free_log_odds) last_free_s_[i] = frame_time_s_;
  if (cells_[i] < 0.0f) transient_[i] = 0;
}

// Amanatides & Woo grid traversal of the segment from -> to, marking every cell it crosses as
// free (the end cell only when include_end).
void OccupancyGrid::cast_free(const Eigen::Vector2d& from, const Eigen::Vector2d& to, bool include_end) {
  const double res = options_.resolution_m;
  const Eigen::Vector2d a = (from - options_.origin_xy_m) / res;
  const Eigen::Vector2d b = (to - options_.origin_xy_m) / res;
  int x = static_cast<int>(std::floor(a.x())), y = static_cast<int>(std::floor(a.y()));
  const int ex = static_cast<int>(std::floor(b.x())), ey = static_cast<int>(std::floor(b.y()));
  const Eigen::Vector2d d = b - a;
  const int sx = d.x() > 0 ? 1 : -1, sy = d.y() > 0 ? 1 : -1;
  const double inf = std::numeric_limits<double>::infinity();
  const double tdx = d.x() != 0.0 ? std::abs(1.0 / d.x()) : inf;
  const double tdy = d.y() != 0.0 ? std::abs(1.0 / d.y()) : inf;
  double tmx = d.x() != 0.0 ? ((sx > 0 ? (x + 1 - a.x()) : (a.x() - x)) * tdx) : inf;
  double tmy = d.y() != 0.0 ? ((sy > 0 ? (y + 1 - a.y()) : (a.y() - y)) * tdy) : inf;
  const int max_steps = std::abs(ex - x) + std::abs(ey - y) + 2;
  for (int k = 0; k < max_steps; ++k) {
    if (x == ex && y == ey) {
      if (include_end) miss({x, y});
      return;
    }
    miss({x, y});
    if (tmx < tmy) {
      tmx += tdx;
      x += sx;
    } else {
      tmy += tdy;
      y += sy;
    }
  }
}

void OccupancyGrid::decay(double dt_s, const Eigen::Vector2d& eye_xy, const Eigen::Vector2d& view_dir,
                          double half_fov_rad, double near_m) {
  if (dt_s <= 0.0) return;
  if (options_.transient_tau_s > 0.0 && !transient_list_.empty()) {  // wherever they are
    const float f = static_cast<float>(std::exp(-dt_s / options_.transient_tau_s));
    std::size_t keep = 0;
    for (const std::size_t i : transient_list_) {
      if (!transient_[i]) continue;  // became free: dropped from the list
      if (seen_[i] != frame_) cells_[i] *= f;
      if (std::abs(cells_[i]) < 0.5f * static_cast<float>(options_.unknown_log_odds)) {
        cells_[i] = 0.0f;
        transient_[i] = 0;
        continue;
      }
      transient_list_[keep++] = i;
    }
    transient_list_.resize(keep);
  }
  const bool memory = options_.decay_memory_tau_s > 0.0;
  const bool in_view = options_.decay_in_view_tau_s > 0.0 && view_dir.squaredNorm() > 0.0;
  if (!memory && !in_view) return;
  const float f_view = in_view ? static_cast<float>(std::exp(-dt_s / options_.decay_in_view_tau_s)) : 1.0f;
  const float f_mem = memory ? static_cast<float>(std::exp(-dt_s / options_.decay_memory_tau_s)) : 1.0f;
  const double cos_half = std::cos(half_fov_rad);
  const double range = options_.max_range_m;
  int x0, x1, y0, y1;
  if (memory) {
    if (touched_max_x_ < touched_min_x_) return;
    x0 = touched_min_x_, x1 = touched_max_x_, y0 = touched_min_y_, y1 = touched_max_y_;
  } else {
    const Cell lo = cell_of(eye_xy - Eigen::Vector2d(range, range));
    const Cell hi = cell_of(eye_xy + Eigen::Vector2d(range, range));
    x0 = std::max(lo.x, 0), y0 = std::max(lo.y, 0);
    x1 = std::min(hi.x, width() - 1), y1 = std::min(hi.y, height() - 1);
  }
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const std::size_t i = index({x, y});
      if (cells_[i] == 0.0f || seen_[i] == frame_ || transient_[i]) continue;
      bool in_wedge = false;
      if (in_view) {
        const Eigen::Vector2d v = centre_of({x, y}) - eye_xy;
        const double dist = v.norm();
        in_wedge = dist >= near_m && dist <= range && v.dot(view_dir) >= cos_half * dist;
      }
      cells_[i] *= in_wedge ? f_view : f_mem;
    }
  }
}

GridUpdateStats OccupancyGrid::integrate_depth(api::Time t, const api::Image& depth,
                                               const api::CameraIntrinsics& K,
                                               const Eigen::Isometry3d& T_world_camera) {
  GridUpdateStats stats;
  auto reject = [&stats](const char* why) {
    stats.rejected = true;
    stats.reason = why;
    return stats;
  };
  if (depth.empty()) return reject("empty depth image");
  if (depth.format != api::PixelFormat::kDepthU16 && depth.format != api::PixelFormat::kDepthF32) {
    return reject("depth image is neither kDepthU16 nor kDepthF32");
  }
  if (depth.width != K.width || depth.height != K.height) {
    return reject("depth image size differs from the intrinsics");
  }
  const std::size_t bpp = static_cast<std::size_t>(api::bytes_per_pixel(depth.format));
  if (depth.step < bpp * static_cast<std::size_t>(depth.width) ||
      depth.data->size() < depth.step * static_cast<std::size_t>(depth.height)) {
    return reject("depth buffer smaller than its size says");
  }
  if (!(K.fx > 0.0) || !(K.fy > 0.0) || !std::isfinite(K.cx) || !std::isfinite(K.cy)) {
    return reject("invalid intrinsics");
  }
  if (depth.format == api::PixelFormat::kDepthU16 && !(depth.depth_scale > 0.0)) {
    return reject("invalid depth_scale");
  }
  if (!finite(T_world_camera)) return reject("non-finite camera pose");

  ++frame_;
  frame_time_s_ = t.seconds();
  if (frame_ == 0) {  // wrapped: reset the marks so stale ones cannot match
    std::fill(seen_.begin(), seen_.end(), 0);
    std::fill(end_mark_.begin(), end_mark_.end(), 0);
    std::fill(hit_mark_.begin(), hit_mark_.end(), 0);
    frame_ = 1;
  }
  const Eigen::Vector3d n = options_.floor_plane.head<3>();
  const double plane_d = options_.floor_plane[3];
  const Eigen::Vector3d eye = T_world_camera.translation();
  const Eigen::Vector2d eye_xy = eye.head<2>();
  const double h_eye = n.dot(eye) + plane_d;
  const Eigen::Matrix3d R = T_world_camera.linear();
  const double h_min = options_.min_obstacle_height_m, h_max = options_.max_obstacle_height_m;
  const double h_clear = options_.clear_height_m;
  const double range = options_.max_range_m;
  const int stride = options_.pixel_stride;
  const double scale = depth.format == api::PixelFormat::kDepthU16 ? 1.0 / depth.depth_scale : 1.0;
  const std::uint8_t* base = depth.data->data();

  std::vector<Ray> rays;
  rays.reserve(static_cast<std::size_t>((depth.width / stride + 1) * (depth.height / stride + 1)));
  for (int v = stride / 2; v < depth.height; v += stride) {
    const std::uint8_t* row = base + static_cast<std::size_t>(v) * depth.step;
    for (int u = stride / 2; u < depth.width; u += stride) {
      double z;
      if (depth.format == api::PixelFormat::kDepthU16) {
        std::uint16_t raw;
        std::memcpy(&raw, row + 2 * static_cast<std::size_t>(u), 2);
        if (raw == 0) continue;
        z = raw * scale;
      } else {
        float f;
        std::memcpy(&f, row + 4 * static_cast<std::size_t>(u), 4);
        if (!(f > 0.0f) || !std::isfinite(f)) continue;
        z = f;
      }
      if (z < options_.min_range_m) continue;
      const Eigen::Vector3d p_cam((u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z);
      const Eigen::Vector3d p = R * p_cam + eye;
      const Eigen::Vector2d p_xy = p.head<2>();
      const double r = (p_xy - eye_xy).norm();
      if (r < 1e-6) continue;
      ++stats.points_used;
      const double h = n.dot(p) + plane_d;
      const bool hit = h >= h_min && h <= h_max && r <= range;
      if (hit) {
        ++stats.obstacle_points;
        const Cell c = cell_of(p_xy);
        if (inside(c)) {
          const std::size_t i = index(c);
          if (hit_mark_[i] != frame_) {
            hit_mark_[i] = frame_;
            seen_[i] = frame_;
            if (cells_[i] < 0.0f) cells_[i] = 0.0f;
            add(i, static_cast<float>(options_.log_odds_hit));
            if (options_.transient_tau_s > 0.0 && !transient_[i] &&
                frame_time_s_ - last_free_s_[i] <= options_.transient_after_free_s) {
              transient_[i] = 1;
              transient_list_.push_back(i);
            }
          }
        }
      }
      // Free: the part s in [s_a, s_b] of eye -> p that runs below clear_height and within range.
      // Height along the ray: h_eye + s (h - h_eye).
      double s_a = 0.0, s_b = std::min(1.0, range / r);
      const double dh = h - h_eye;
      if (std::abs(dh) < 1e-9) {
        if (h_eye > h_clear) continue;
      } else if (dh < 0.0) {
        s_a = std::max(s_a, (h_eye - h_clear) / -dh);
      } else {
        s_b = std::min(s_b, (h_clear - h_eye) / dh);
      }
      if (h > h_max) s_b = std::min(s_b, 0.999);  // an overhang's own cell says nothing
      if (s_b <= s_a) continue;
      const bool floor_end = h < h_min && s_b >= 1.0;
      rays.push_back({eye_xy + s_a * (p_xy - eye_xy), eye_xy + s_b * (p_xy - eye_xy), floor_end || s_b < 1.0});
    }
  }
  // Free space: one ray per distinct end cell (near the camera many pixels share one).
  for (const Ray& ray : rays) {
    const Cell c = cell_of(ray.end_xy);
    if (inside(c)) {
      const std::size_t i = index(c);
      if (end_mark_[i] == frame_) continue;
      end_mark_[i] = frame_;
    }
    cast_free(ray.begin_xy, ray.end_xy, ray.include_end);
    ++stats.rays_cast;
  }

  // Decay of unobserved cells in the view wedge, beyond the near blind zone: the horizontal
  // distance at which the lowest image rows reach the obstacle band's bottom.
  Eigen::Vector2d view_dir = R.col(2).head<2>();
  double near_m = 0.0;
  if (view_dir.norm() > 1e-3) {
    view_dir.normalize();
    for (const double u : {K.cx, 0.0, static_cast<double>(K.width - 1)}) {
      const Eigen::Vector3d ray = R * Eigen::Vector3d((u - K.cx) / K.fx, (K.height - 1 - K.cy) / K.fy, 1.0);
      const double dh = n.dot(ray);  // height change per unit of camera z
      if (dh < 0.0 && h_eye > h_min) {
        const double s = (h_eye - h_min) / -dh;
        near_m = std::max(near_m, (ray * s).head<2>().norm());
      } else {
        near_m = std::numeric_limits<double>::infinity();  // the bottom rows never reach the band
      }
    }
  } else {
    view_dir.setZero();
  }
  const double half_fov = std::atan2(0.5 * K.width, K.fx);
  const double dt = last_t_ ? std::clamp(api::seconds_between(t, *last_t_), 0.0, 1.0) : 0.0;
  last_t_ = t;
  decay(dt, eye_xy, view_dir, half_fov, near_m);
  ++version_;
  return stats;
}

std::optional<Eigen::AlignedBox2i> OccupancyGrid::known_bounds() const {
  if (touched_max_x_ < touched_min_x_) return std::nullopt;
  Eigen::AlignedBox2i box;
  const float thr = static_cast<float>(options_.unknown_log_odds);
  for (int y = touched_min_y_; y <= touched_max_y_; ++y) {
    for (int x = touched_min_x_; x <= touched_max_x_; ++x) {
      if (std::abs(cells_[index({x, y})]) >= thr) box.extend(Eigen::Vector2i(x, y));
    }
  }
  if (box.isEmpty()) return std::nullopt;
  return box;
}

GridSnapshot OccupancyGrid::snapshot(bool crop_to_known) const {
  GridSnapshot s;
  s.resolution_m = options_.resolution_m;
  s.version = version_;
  int x0 = 0, y0 = 0, x1 = width() - 1, y1 = height() - 1;
  if (crop_to_known) {
    const auto box = known_bounds();
    if (!box) {
      s.origin_x_m = options_.origin_xy_m.x();
      s.origin_y_m = options_.origin_xy_m.y();
      return s;  // nothing known: an empty grid
    }
    x0 = std::max(box->min().x() - 1, 0), y0 = std::max(box->min().y() - 1, 0);
    x1 = std::min(box->max().x() + 1, width() - 1), y1 = std::min(box->max().y() + 1, height() - 1);
  }
  s.width = x1 - x0 + 1;
  s.height = y1 - y0 + 1;
  s.origin_x_m = options_.origin_xy_m.x() + x0 * options_.resolution_m;
  s.origin_y_m = options_.origin_xy_m.y() + y0 * options_.resolution_m;
  s.cells.resize(static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height));
  const float thr = static_cast<float>(options_.unknown_log_odds);
  std::size_t k = 0;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const float l = cells_[index({x, y})];
      if (std::abs(l) < thr) {
        s.cells[k++] = -1;
      } else {
        const double p = 1.0 / (1.0 + std::exp(-static_cast<double>(l)));
        s.cells[k++] = static_cast<std::int8_t>(std::clamp(std::lround(100.0 * p), 0L, 100L));
      }
    }
  }
  return s;
}

}  // namespace nav
