// The z-buffer rasterizer. Two passes per frame:
//   1. visibility: every face is transformed to the camera, clipped at the near plane, projected,
//      and scan-converted as a convex polygon; per pixel the inverse depth w = 1/z of the face's
//      plane (an affine function of the pixel coordinates for a planar face) is depth-tested and
//      the winning face index stored. No texturing here, so overdraw is cheap.
//   2. resolve: per pixel, the winning face's perspective-correct texture coordinates (s w, t w
//      are affine in the pixel too), the mip level from their analytic screen derivatives, a
//      bilinear texture sample, shading, sensor noise and the depth model.
#include "sim/render/renderer.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "sim/render/rng.hpp"

namespace sim::render {

using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using slam::geometry::SE3;
using slam::geometry::SO3;

struct Renderer::FaceRaster {
  float aw, bw, cw;  // w = 1/z = aw u + bw v + cw
  float as, bs, cs;  // s w
  float at, bt, ct;  // t w
  float abs_d;       // distance of the face's plane from the camera centre (m)
  float shade;       // flat lighting term
  float tint[3];
  const Texture* texture;
  ObjectId object;
};

namespace {

constexpr std::uint32_t kNoFace = 0xFFFFFFFFu;
constexpr int kGaussBits = 12;
constexpr double kPi = 3.14159265358979323846;

// Inverse of the standard normal CDF (P. J. Acklam's rational approximation, |rel err| < 1.2e-9).
double inverse_normal_cdf(double p) {
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                                 -2.759285104469687e+02, 1.383577518672690e+02,
                                 -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                                 -1.556989798598866e+02, 6.680131188771972e+01,
                                 -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                                 -2.400758277161838e+00, -2.549732539343734e+00,
                                 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                                 2.445134137142996e+00, 3.754408661907416e+00};
  const double plow = 0.02425;
  if (p < plow) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - plow) return -inverse_normal_cdf(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

// Sutherland-Hodgman clip of a convex polygon against z >= near (camera frame).
int clip_near(const Vector3d* in, int n, double near, Vector3d* out) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const Vector3d& a = in[i];
    const Vector3d& b = in[(i + 1) % n];
    const bool a_in = a.z() >= near, b_in = b.z() >= near;
    if (a_in) out[m++] = a;
    if (a_in != b_in) {
      const double s = (near - a.z()) / (b.z() - a.z());
      Vector3d p = a + s * (b - a);
      p.z() = near;
      out[m++] = p;
    }
  }
  return m;
}

// Clamped to [0, 255] and truncated (callers add 0.5 to round): min/max compile to minss/maxss
// (minps/maxps when vectorized).
std::uint8_t clamp_u8(float v) {
  return static_cast<std::uint8_t>(static_cast<int>(std::min(std::max(v, 0.0f), 255.0f)));
}

// Rounded and clamped to 0..255; integer clamping compiles to branch-free code. |v| < 1e6 here.
std::uint8_t to_u8(float v) {
  const int i = static_cast<int>(v + 0.5f);  // truncation: values in (-1, 0) give 0 as wanted
  return static_cast<std::uint8_t>(i < 0 ? 0 : (i > 255 ? 255 : i));
}

}  // namespace

Renderer::Renderer(const RenderOptions& options) : options_(options) {
  const auto& k = options.intrinsics;
  if (k.width <= 0 || k.height <= 0 || !(k.fx > 0.0) || !(k.fy > 0.0)) {
    throw std::invalid_argument("renderer: image size and focal lengths must be > 0");
  }
  for (double c : k.distortion) {
    if (c != 0.0) {
      throw std::invalid_argument(
          "renderer: the simulated camera is an ideal pinhole; distortion must be zero");
    }
  }
  if (!(options.near_clip_m > 0.0)) throw std::invalid_argument("renderer: near_clip_m must be > 0");
  if (!(options.min_depth_m < options.max_depth_m)) {
    throw std::invalid_argument("renderer: min_depth_m must be < max_depth_m");
  }
  if (!(options.depth_scale > 0.0)) throw std::invalid_argument("renderer: depth_scale must be > 0");
  if (!(options.max_depth_m * options.depth_scale < 1e9)) {
    throw std::invalid_argument("renderer: max_depth_m * depth_scale must be < 1e9");
  }
  if (!(options.grazing_limit_deg > 0.0 && options.grazing_limit_deg <= 90.0)) {
    throw std::invalid_argument("renderer: grazing_limit_deg must be in (0, 90]");
  }
  width_ = k.width;
  height_ = k.height;
  const std::size_t n = static_cast<std::size_t>(width_) * height_;
  ray_inv_norm_.resize(n);
  vignette_.resize(n);
  ones_.assign(n, 1.0f);
  const double r_max2 = std::max(k.cx * k.cx, (width_ - 1 - k.cx) * (width_ - 1 - k.cx)) +
                        std::max(k.cy * k.cy, (height_ - 1 - k.cy) * (height_ - 1 - k.cy));
  for (int v = 0; v < height_; ++v) {
    for (int u = 0; u < width_; ++u) {
      const double xn = (u - k.cx) / k.fx, yn = (v - k.cy) / k.fy;
      const std::size_t i = static_cast<std::size_t>(v) * width_ + u;
      ray_inv_norm_[i] = static_cast<float>(1.0 / std::sqrt(xn * xn + yn * yn + 1.0));
      const double r2 = ((u - k.cx) * (u - k.cx) + (v - k.cy) * (v - k.cy)) / std::max(r_max2, 1.0);
      vignette_[i] = static_cast<float>(std::max(0.0, 1.0 - options.vignetting * r2));
    }
  }
  // Unit-variance Gaussian quantiles, truncated at 3.5 sigma and renormalized.
  const int m = 1 << kGaussBits;
  gauss_table_.resize(m);
  double var = 0.0;
  std::vector<double> g(m);
  for (int i = 0; i < m; ++i) {
    g[i] = std::clamp(inverse_normal_cdf((i + 0.5) / m), -3.5, 3.5);
    var += g[i] * g[i];
  }
  const double inv_sd = 1.0 / std::sqrt(var / m);
  for (int i = 0; i < m; ++i) gauss_table_[i] = static_cast<float>(g[i] * inv_sd);
  inv_depth_.resize(n);
  face_index_.resize(n);
}

Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&&) noexcept = default;
Renderer::~Renderer() = default;

RenderedFrame Renderer::render(const Scene& scene, api::Time t, const SE3& T_world_camera,
                               std::uint64_t noise_seed) {
  const auto& k = options_.intrinsics;
  const double fx = k.fx, fy = k.fy, cx = k.cx, cy = k.cy;
  const double near = options_.near_clip_m;
  const std::size_t n_px = static_cast<std::size_t>(width_) * height_;

  faces_.clear();
  scene.collect_faces(t, faces_);
  rasters_.clear();
  std::fill(inv_depth_.begin(), inv_depth_.end(), 0.0f);
  std::fill(face_index_.begin(), face_index_.end(), kNoFace);

  const SE3 T_camera_world = T_world_camera.inverse();
  const Matrix3d R = T_camera_world.rotation();
  const Vector3d tr = T_camera_world.translation();
  const Vector3d camera_in_world = T_world_camera.translation();
  const Lighting& light = scene.lighting();

  // Frustum side planes through the image border (pixel edges at -0.5 and size - 0.5).
  const double x_left = (-0.5 - cx) / fx, x_right = (width_ - 0.5 - cx) / fx;
  const double y_top = (-0.5 - cy) / fy, y_bottom = (height_ - 0.5 - cy) / fy;
  constexpr double kEps = 1e-4;  // px: pixel centres this close outside an edge are covered

  for (const Face& f : faces_) {
    Vector3d pc[4];
    bool any_front = false, any_right_of_left = false, any_left_of_right = false;
    bool any_below_top = false, any_above_bottom = false;
    for (int i = 0; i < f.vertex_count; ++i) {
      pc[i] = R * f.vertices[i] + tr;
      const Vector3d& p = pc[i];
      any_front |= p.z() >= near;
      any_right_of_left |= p.x() >= x_left * p.z();
      any_left_of_right |= p.x() <= x_right * p.z();
      any_below_top |= p.y() >= y_top * p.z();
      any_above_bottom |= p.y() <= y_bottom * p.z();
    }
    if (!any_front || !any_right_of_left || !any_left_of_right || !any_below_top ||
        !any_above_bottom) {
      continue;
    }
    const Vector3d n_world = f.normal();
    const Vector3d n_cam = R * n_world;
    const double d = n_cam.dot(pc[0]);  // plane: n . p = d
    if (std::abs(d) < 1e-7) continue;    // seen exactly edge-on

    Vector3d clipped[8];
    const int m = clip_near(pc, f.vertex_count, near, clipped);
    if (m < 3) continue;
    double px[8], py[8];
    double y_min = 1e300, y_max = -1e300;
    for (int i = 0; i < m; ++i) {
      px[i] = fx * clipped[i].x() / clipped[i].z() + cx;
      py[i] = fy * clipped[i].y() / clipped[i].z() + cy;
      y_min = std::min(y_min, py[i]);
      y_max = std::max(y_max, py[i]);
    }
    const int row_begin = std::max(0, static_cast<int>(std::ceil(y_min - kEps)));
    const int row_end = std::min(height_ - 1, static_cast<int>(std::floor(y_max + kEps)));
    if (row_begin > row_end) continue;

    // Plane and texture coefficients, affine in the pixel (u, v).
    FaceRaster fr;
    const double aw = n_cam.x() / (fx * d), bw = n_cam.y() / (fy * d);
    const double cw = (n_cam.z() - n_cam.x() * cx / fx - n_cam.y() * cy / fy) / d;
    fr.aw = static_cast<float>(aw);
    fr.bw = static_cast<float>(bw);
    fr.cw = static_cast<float>(cw);
    const Texture& tex = scene.texture(f.texture);
    auto affine = [&](const Vector3d& axis, int period, float& a, float& b, float& c) {
      const Vector3d g = R * axis;  // s = g . p_camera + h
      double h = axis.dot(camera_in_world - f.tex_origin);
      h -= period * std::floor(h / period);  // the texture repeats: keep values small
      a = static_cast<float>(g.x() / fx + h * aw);
      b = static_cast<float>(g.y() / fy + h * bw);
      c = static_cast<float>(g.z() - g.x() * cx / fx - g.y() * cy / fy + h * cw);
    };
    affine(f.tex_s, tex.width(), fr.as, fr.bs, fr.cs);
    affine(f.tex_t, tex.height(), fr.at, fr.bt, fr.ct);
    fr.abs_d = static_cast<float>(std::abs(d));
    const Vector3d n_facing = d > 0.0 ? Vector3d(-n_world) : n_world;
    fr.shade = light.ambient +
               light.diffuse * static_cast<float>(std::max(0.0, n_facing.dot(light.to_light_world)));
    for (int c = 0; c < 3; ++c) fr.tint[c] = f.tint[c];
    fr.texture = &tex;
    fr.object = f.object;
    const auto face_id = static_cast<std::uint32_t>(rasters_.size());
    rasters_.push_back(fr);

    // Scan conversion of the convex polygon.
    for (int y = row_begin; y <= row_end; ++y) {
      const double yc = std::clamp(static_cast<double>(y), y_min, y_max);
      double x_lo = 1e300, x_hi = -1e300;
      for (int i = 0; i < m; ++i) {
        const int j = (i + 1) % m;
        const double y0 = py[i], y1 = py[j];
        if ((yc < y0 && yc < y1) || (yc > y0 && yc > y1)) continue;
        if (y0 == y1) {
          x_lo = std::min({x_lo, px[i], px[j]});
          x_hi = std::max({x_hi, px[i], px[j]});
        } else {
          const double x = px[i] + (yc - y0) * (px[j] - px[i]) / (y1 - y0);
          x_lo = std::min(x_lo, x);
          x_hi = std::max(x_hi, x);
        }
      }
      if (x_lo > x_hi) continue;
      const int col_begin = std::max(0, static_cast<int>(std::ceil(x_lo - kEps)));
      const int col_end = std::min(width_ - 1, static_cast<int>(std::floor(x_hi + kEps)));
      const float w_row = static_cast<float>(bw * y + cw);
      const float a = fr.aw;
      float* depth_row = inv_depth_.data() + static_cast<std::size_t>(y) * width_;
      std::uint32_t* id_row = face_index_.data() + static_cast<std::size_t>(y) * width_;
      for (int x = col_begin; x <= col_end; ++x) {
        const float w = w_row + a * static_cast<float>(x);
        const float old = depth_row[x];
        const std::uint32_t old_id = id_row[x];
        const bool closer = w > old;
        depth_row[x] = closer ? w : old;
        id_row[x] = closer ? face_id : old_id;
      }
    }
  }

  // ---- resolve ----
  // Output buffers: reuse last frame's when the caller has released them (use_count() == 1 means
  // this renderer is the only owner, and nobody can gain a new reference from nothing), which
  // saves the allocation, zeroing and page faults of ~1.5 MB per frame.
  if (!color_buffer_ || color_buffer_.use_count() > 1) {
    color_buffer_ = std::make_shared<std::vector<std::uint8_t>>(n_px * 3);
  }
  if (!depth_buffer_ || depth_buffer_.use_count() > 1) {
    depth_buffer_ = std::make_shared<std::vector<std::uint8_t>>(n_px * 2);
  }
  const std::shared_ptr<std::vector<std::uint8_t>>& color_data = color_buffer_;
  const std::shared_ptr<std::vector<std::uint8_t>>& depth_data = depth_buffer_;
  RenderedFrame out;
  if (options_.output_labels) out.labels.assign(n_px, kNoObject);
  std::uint8_t* rgb = color_data->data();
  std::uint8_t* dep = depth_data->data();

  const float cos_limit = static_cast<float>(std::cos(options_.grazing_limit_deg * kPi / 180.0));
  const float min_z = static_cast<float>(options_.min_depth_m);
  const float max_z = static_cast<float>(options_.max_depth_m);
  const double scale = options_.depth_scale;
  const bool depth_noise = options_.depth_noise;
  const float color_sigma = static_cast<float>(options_.color_noise_levels);
  const bool color_noise = color_sigma > 0.0f;
  const bool shading = options_.shading;
  const float headlight = light.headlight;
  const float inv_range = 1.0f / std::max(1e-3f, light.headlight_range_m);
  const std::uint64_t noise_base = mix64(noise_seed ^ 0xD1B54A32D192ED03ULL);
  const Matrix3d R_world_camera = T_world_camera.rotation();
  const float sky_z[3] = {static_cast<float>(light.sky_zenith[0]),
                          static_cast<float>(light.sky_zenith[1]),
                          static_cast<float>(light.sky_zenith[2])};
  const float sky_h[3] = {static_cast<float>(light.sky_horizon[0]),
                          static_cast<float>(light.sky_horizon[1]),
                          static_cast<float>(light.sky_horizon[2])};
  const float* gauss = gauss_table_.data();
  constexpr std::uint64_t kGaussMask = (1u << kGaussBits) - 1;

  // Sky: elevation of the viewing ray, (R_wc row 2 . (x_n, y_n, 1)) / |ray|, affine numerator.
  const float up_a = static_cast<float>(R_world_camera(2, 0) / fx);
  const float up_b = static_cast<float>(R_world_camera(2, 1) / fy);
  const float up_c = static_cast<float>(R_world_camera(2, 2) - R_world_camera(2, 0) * cx / fx -
                                        R_world_camera(2, 1) * cy / fy);
  const float sigma_base = static_cast<float>(options_.noise.sigma_base_m);
  const float sigma_quad = static_cast<float>(options_.noise.quadratic_per_m);
  const float sigma_z0 = static_cast<float>(options_.noise.z_offset_m);
  const float fscale = static_cast<float>(scale);
  constexpr int kMaxRun = Texture::LevelView::kMaxRun;
  float run_z[kMaxRun], run_s[kMaxRun], run_t[kMaxRun], run_cos[kMaxRun], run_gd[kMaxRun], run_gc[kMaxRun];
  std::uint32_t run_texel[kMaxRun];
  std::uint16_t run_q[kMaxRun];
  std::uint8_t run_r[kMaxRun], run_g[kMaxRun], run_b[kMaxRun];

  // Mip level at pixel (u, v) of a face: log2 of the larger texel footprint derivative, rounded.
  auto mip_level = [&](const FaceRaster& F, float fu, float fv, float w) {
    const float z = 1.0f / w;
    const float s = (F.as * fu + F.bs * fv + F.cs) * z;
    const float tt = (F.at * fu + F.bt * fv + F.ct) * z;
    const float dsdu = (F.as - s * F.aw) * z, dtdu = (F.at - tt * F.aw) * z;
    const float dsdv = (F.bs - s * F.bw) * z, dtdv = (F.bt - tt * F.bw) * z;
    const float rho2 = std::max(dsdu * dsdu + dtdu * dtdu, dsdv * dsdv + dtdv * dtdv);
    const int e = static_cast<int>((std::bit_cast<std::uint32_t>(rho2) >> 23) & 0xFF) - 127;
    return std::max(0, (e + 1) >> 1);
  };
  auto falloff = [&](float w) {  // camera light: 1 / (1 + (z / range)^2)
    const float zr = inv_range / w;
    return 1.0f / (1.0f + zr * zr);
  };

  for (int v = 0; v < height_; ++v) {
    const float fv = static_cast<float>(v);
    const std::size_t row = static_cast<std::size_t>(v) * width_;
    int u = 0;
    while (u < width_) {
      // A run of pixels seeing the same face (at most kMaxRun long).
      const std::uint32_t fi = face_index_[row + u];
      int end = u + 1;
      while (end < width_ && end - u < kMaxRun && face_index_[row + end] == fi) ++end;
      if (fi == kNoFace) {
        for (int x = u; x < end; ++x) {
          const std::size_t i = row + x;
          float cn = 0.0f;
          if (color_noise) {
            const std::uint64_t h = mix64(noise_base + i * 0x9E3779B97F4A7C15ULL);
            cn = color_sigma * gauss[(h >> 20) & kGaussMask];
          }
          const float up = (up_a * static_cast<float>(x) + up_b * fv + up_c) * ray_inv_norm_[i];
          const float sky_t = std::min(std::max(up * 2.5f, 0.0f), 1.0f);
          for (int c = 0; c < 3; ++c) rgb[3 * i + c] = to_u8(sky_h[c] + (sky_z[c] - sky_h[c]) * sky_t + cn);
          const std::uint16_t q = 0;
          std::memcpy(dep + 2 * i, &q, sizeof q);
        }
        u = end;
        continue;
      }
      const FaceRaster& F = rasters_[fi];
      const float fu0 = static_cast<float>(u), fu1 = static_cast<float>(end - 1);
      const float w0 = inv_depth_[row + u], w1 = inv_depth_[row + end - 1];
      // The blurrier of the two ends: no aliasing inside the run.
      const Texture::LevelView tex =
          F.texture->level_view(std::max(mip_level(F, fu0, fv, w0), mip_level(F, fu1, fv, w1)));
      float light0 = 1.0f, dlight = 0.0f;
      if (shading) {  // camera-light falloff, linear across the run (it varies slowly)
        light0 = headlight * falloff(w0);
        dlight = end - 1 > u ? (headlight * falloff(w1) - light0) / (fu1 - fu0) : 0.0f;
      }
      const float tint_r = F.tint[0], tint_g = F.tint[1], tint_b = F.tint[2];
      const int n = end - u;
      const std::size_t i0 = row + u;
      // Stage 1 (vectorizable): depth, texture coordinates, incidence.
      for (int j = 0; j < n; ++j) {
        const float fu = static_cast<float>(u + j);
        const float w = inv_depth_[i0 + j];
        const float z = 1.0f / w;
        run_z[j] = z;
        run_s[j] = (F.as * fu + F.bs * fv + F.cs) * z;
        run_t[j] = (F.at * fu + F.bt * fv + F.ct) * z;
        run_cos[j] = std::min(1.0f, w * F.abs_d * ray_inv_norm_[i0 + j]);
      }
      // Stage 2 (scalar): texture fetches and noise draws.
      tex.sample_run(run_s, run_t, n, run_texel);
      for (int j = 0; j < n; ++j) {
        std::uint64_t h = 0;
        if (depth_noise || color_noise) h = mix64(noise_base + (i0 + j) * 0x9E3779B97F4A7C15ULL);
        run_gd[j] = depth_noise ? gauss[h & kGaussMask] : 0.0f;
        run_gc[j] = color_noise ? color_sigma * gauss[(h >> 20) & kGaussMask] : 0.0f;
      }
      // Stage 3 (vectorizable): shading, colour, depth model.
      const float shade = shading ? F.shade : 1.0f;
      const float light_step = shading ? dlight : 0.0f;
      const float light_base = shading ? light0 : 0.0f;
      const float* vig = shading ? vignette_.data() + i0 : ones_.data();
      for (int j = 0; j < n; ++j) {
        const float lum = (shade + (light_base + light_step * static_cast<float>(j)) * run_cos[j]) * vig[j];
        const std::uint32_t texel = run_texel[j];
        const float cn = run_gc[j] + 0.5f;
        run_r[j] = clamp_u8(static_cast<float>(texel & 0xFFu) * (tint_r * lum) + cn);
        run_g[j] = clamp_u8(static_cast<float>((texel >> 8) & 0xFFu) * (tint_g * lum) + cn);
        run_b[j] = clamp_u8(static_cast<float>((texel >> 16) & 0xFFu) * (tint_b * lum) + cn);
        const float z = run_z[j];
        const float dz = z - sigma_z0;
        const float zn = z + (sigma_base + sigma_quad * dz * dz) * run_gd[j];
        const float units = std::min(std::max(zn * fscale + 0.5f, 0.0f), 65535.0f);
        const bool valid = z >= min_z && z <= max_z && run_cos[j] >= cos_limit;
        run_q[j] = valid ? static_cast<std::uint16_t>(static_cast<int>(units)) : std::uint16_t{0};
      }
      std::uint8_t* out_rgb = rgb + 3 * i0;
      for (int j = 0; j < n; ++j) {
        out_rgb[3 * j + 0] = run_r[j];
        out_rgb[3 * j + 1] = run_g[j];
        out_rgb[3 * j + 2] = run_b[j];
      }
      std::memcpy(dep + 2 * i0, run_q, 2 * static_cast<std::size_t>(n));
      if (options_.output_labels) {
        for (int j = 0; j < n; ++j) out.labels[i0 + j] = F.object;
      }
      u = end;
    }
  }

  out.color.width = width_;
  out.color.height = height_;
  out.color.format = api::PixelFormat::kRgb8;
  out.color.step = static_cast<std::size_t>(width_) * 3;
  out.color.data = color_data;
  out.depth.width = width_;
  out.depth.height = height_;
  out.depth.format = api::PixelFormat::kDepthU16;
  out.depth.depth_scale = scale;
  out.depth.step = static_cast<std::size_t>(width_) * 2;
  out.depth.data = depth_data;
  out.faces_drawn = rasters_.size();
  return out;
}

SE3 look_at(const Vector3d& eye, const Vector3d& target, const Vector3d& world_up) {
  const Vector3d z = (target - eye).normalized();
  Vector3d x = z.cross(world_up);
  if (x.norm() < 1e-9) x = z.unitOrthogonal();  // looking straight along world_up
  x.normalize();
  const Vector3d y = z.cross(x);
  Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return SE3(SO3::from_matrix(R), eye);
}

SE3 robot_camera_pose(const Vector2d& xy, double yaw_rad, double height_m, double tilt_down_rad,
                      double ground_z_m) {
  const Vector3d eye(xy.x(), xy.y(), ground_z_m + height_m);
  const Vector3d forward(std::cos(yaw_rad) * std::cos(tilt_down_rad),
                         std::sin(yaw_rad) * std::cos(tilt_down_rad), -std::sin(tilt_down_rad));
  return look_at(eye, eye + forward);
}

}  // namespace sim::render
