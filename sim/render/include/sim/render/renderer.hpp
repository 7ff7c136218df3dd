#pragma once
/// @file
/// The RGB-D renderer: a z-buffer rasterizer of the scene's planar faces, with a depth sensor
/// model in the style of an Intel RealSense D435i (range limits, noise growing with distance,
/// dropout at grazing angles).
///
/// Camera model: pinhole, *no distortion* (the simulated camera is ideal; intrinsics with
/// non-zero distortion coefficients are rejected). Camera frame: x right, y down, z forward
/// (optical axis). Pixel (u, v) with integer coordinates is the centre of the pixel, as in OpenCV
/// and TUM: u = fx x / z + cx. Depth is the camera z of the surface seen through the pixel centre
/// (not the ray length), from the analytic plane of the face: no interpolation error.

#include <cstdint>
#include <memory>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "api/time.hpp"
#include "sim/render/scene.hpp"
#include "slam/geometry/se3.hpp"

namespace sim::render {

/// Depth noise sigma(z) = sigma_base_m + quadratic_per_m * (z - z_offset_m)^2 (m), the axial noise
/// model of Nguyen, Izadi & Lovell (3DIMPVT 2012), which also fits a D435i at short range within a
/// factor of ~2. Defaults: 1.2 mm + 1.9 mm/m^2 (z - 0.4 m)^2: 2 mm at 1 m, 6 mm at 2 m, 26 mm at
/// 4 m, 0.11 m at 8 m. The noise is Gaussian, independent per pixel, truncated at 3.5 sigma.
struct DepthNoiseModel {
  double sigma_base_m = 0.0012;
  double quadratic_per_m = 0.0019;
  double z_offset_m = 0.4;
  double sigma(double z_m) const {
    return sigma_base_m + quadratic_per_m * (z_m - z_offset_m) * (z_m - z_offset_m);
  }
};

/// Options of a Renderer.
struct RenderOptions {
  /// Image size and pinhole parameters; distortion must be empty or all zero.
  api::CameraIntrinsics intrinsics;
  double near_clip_m = 0.05;  ///< faces are clipped at camera z = near_clip_m (default 0.05 m)
  double min_depth_m = 0.2;   ///< depth closer than this reads 0 (default 0.2 m)
  double max_depth_m = 8.0;   ///< depth farther than this reads 0 (default 8 m, as a D435i)
  double depth_scale = 5000.0;  ///< depth image units per metre (default 5000, TUM)
  bool depth_noise = true;      ///< add DepthNoiseModel noise (false: ideal, quantized depth)
  DepthNoiseModel noise;
  /// Depth reads 0 where the angle between the viewing ray and the surface normal exceeds this
  /// (deg; default 78): stereo matching fails at grazing incidence.
  double grazing_limit_deg = 78.0;
  /// Colour sensor noise, standard deviation in 8-bit levels (default 1.5; 0 = off). Same value
  /// on the three channels (luminance noise), from the per-frame noise seed.
  double color_noise_levels = 1.5;
  bool shading = true;         ///< Lambert + camera light shading (false: texture colour only)
  double vignetting = 0.25;    ///< brightness loss in the image corners (0..1; default 0.25)
  bool output_labels = false;  ///< fill RenderedFrame::labels (object id per pixel)
};

/// One rendered camera frame.
struct RenderedFrame {
  api::Image color;  ///< PixelFormat::kRgb8, width x height, step = 3 * width
  api::Image depth;  ///< PixelFormat::kDepthU16, depth_scale units per metre, 0 = no depth
  /// Object seen at each pixel (row-major), kNoObject for background; empty unless
  /// RenderOptions::output_labels.
  std::vector<ObjectId> labels;
  std::size_t faces_drawn = 0;  ///< faces that reached the rasterizer (after culling)
};

/// Renders a Scene from a camera pose. Holds its scratch buffers, so render() is not const and
/// one Renderer must not be used by two threads at once (use one Renderer per thread; the Scene
/// may be shared). Single-threaded; ~5 ms for a 640 x 480 indoor frame on the reference machine.
class Renderer {
 public:
  /// Throws std::invalid_argument on bad options (non-zero distortion, non-positive sizes,
  /// min_depth >= max_depth, near_clip <= 0).
  explicit Renderer(const RenderOptions& options);
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;
  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;
  ~Renderer();

  /// Renders `scene` at time t (dynamic objects placed by their Motion) from T_world_camera.
  /// noise_seed selects the frame's depth and colour noise: pass a different value per frame,
  /// e.g. frame_seed(run_seed, frame_index); the same inputs give identical bytes.
  RenderedFrame render(const Scene& scene, api::Time t,
                       const slam::geometry::SE3& T_world_camera, std::uint64_t noise_seed);

  const RenderOptions& options() const { return options_; }

 private:
  struct FaceRaster;  // per-face rasterizer coefficients (renderer.cpp)

  RenderOptions options_;
  int width_ = 0, height_ = 0;
  std::vector<float> ray_inv_norm_;  // 1 / |(x_n, y_n, 1)| per pixel
  std::vector<float> vignette_;      // brightness factor per pixel
  std::vector<float> ones_;          // 1.0 per pixel (vignette when shading is off)
  std::vector<float> gauss_table_;   // unit-variance Gaussian quantiles
  // Scratch, reused between frames.
  std::vector<float> inv_depth_;     // 1 / z per pixel, 0 = empty
  std::vector<std::uint32_t> face_index_;
  std::vector<Face> faces_;
  std::vector<FaceRaster> rasters_;
  std::shared_ptr<std::vector<std::uint8_t>> color_buffer_, depth_buffer_;  // see render()
};

/// T_world_camera of a camera at `eye` looking at `target` (world, m), image "up" towards
/// world_up as far as possible (camera x = right, y = down, z = forward).
slam::geometry::SE3 look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                            const Eigen::Vector3d& world_up = Eigen::Vector3d::UnitZ());

/// T_world_camera of a camera on a ground robot at (x, y, yaw) (yaw from +x), `height_m` above
/// the ground, its optical axis pitched `tilt_down_rad` below the horizontal.
slam::geometry::SE3 robot_camera_pose(const Eigen::Vector2d& xy, double yaw_rad, double height_m,
                                      double tilt_down_rad, double ground_z_m = 0.0);

}  // namespace sim::render
