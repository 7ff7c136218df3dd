#include "frame.hpp"

#include "slam/features/depth.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>

namespace slam::rgbd::internal {

namespace {

double ms_since(double t0_ms) { return thread_cpu_ms() - t0_ms; }

// A texture-less image: the sampled intensities span less than a few grey levels.
bool looks_black(const features::GrayImage& g) {
  int lo = 255, hi = 0;
  for (int y = 0; y < g.height; y += 8) {
    for (int x = 0; x < g.width; x += 8) {
      const int v = g.at(x, y);
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  return hi - lo < 4 || hi < 8;
}

}  // namespace

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

FrameBuilder::FrameBuilder(const OmffOptions& options, const api::Calibration& calibration)
    : options_(options),
      calibration_(calibration),
      camera_(calibration.camera),
      orb_(options.orb),
      lines_(options.lines) {
  if (options_.use_planes) planes_ = std::make_unique<planes::PlaneExtractor>(options_.planes, calibration.camera);
}

double FrameBuilder::depth_at(const api::Image& depth, int u, int v) const {
  return features::depth_at(depth, u, v, options_.min_depth_m, options_.max_depth_m);
}

Frame FrameBuilder::build(const api::ImageFrame& image, std::vector<StageTime>* stages) {
  Frame f;
  f.t = image.t;
  f.features = std::make_shared<map::FrameFeatures>();
  map::FrameFeatures& mf = *f.features;
  const auto& K = calibration_.camera;

  double t0 = thread_cpu_ms();
  features::to_gray(image.color, &gray_);
  const bool black = looks_black(gray_);
  stages->push_back({"gray", ms_since(t0)});

  const api::Image& depth = image.depth;
  f.has_depth = !depth.empty() && depth.width == K.width && depth.height == K.height &&
                (depth.format == api::PixelFormat::kDepthU16 || depth.format == api::PixelFormat::kDepthF32) &&
                depth.data && depth.data->size() >= depth.step * static_cast<std::size_t>(depth.height);
  if (!depth.empty() && (depth.width != K.width || depth.height != K.height)) f.issues |= kIssueSizeMismatch;

  t0 = thread_cpu_ms();
  if (!black) orb_.extract(gray_, &f.orb);
  const features::ScalePyramid& pyr = orb_.pyramid();
  mf.points.reserve(f.orb.size());
  for (auto& kp : f.orb.keypoints) {
    map::KeyPointObs o;
    o.octave = kp.octave;
    o.scale = pyr.scale_factors[static_cast<std::size_t>(std::clamp(kp.octave, 0, pyr.num_levels - 1))];
    if (f.has_depth) {
      o.depth_m = depth_at(depth, static_cast<int>(std::lround(kp.uv.x())), static_cast<int>(std::lround(kp.uv.y())));
    }
    Eigen::Vector2d uv = kp.uv.cast<double>();
    if (camera_.has_distortion()) {
      const Eigen::Vector2d xd((uv.x() - K.cx) / K.fx, (uv.y() - K.cy) / K.fy);
      const Eigen::Vector2d xn = camera_.undistort(xd);
      uv = Eigen::Vector2d(K.fx * xn.x() + K.cx, K.fy * xn.y() + K.cy);
      kp.uv = uv.cast<float>();
    }
    o.uv_px = uv;
    mf.points.push_back(o);
  }
  mf.point_descriptors = f.orb.descriptors;
  f.grid.build(f.orb.keypoints, K.width, K.height, 16.0f);
  stages->push_back({"orb", ms_since(t0)});

  std::vector<planes::WeightedDirection> line_dirs;
  if (options_.use_lines) {
    t0 = thread_cpu_ms();
    if (!black) lines_.extract(gray_, &f.lines);
    mf.lines.reserve(f.lines.size());
    for (auto& seg : f.lines.segments) {
      map::LineObs o;
      if (f.has_depth) {
        if (auto s3 = features::backproject_line(seg, depth, K)) {
          o.has_3d = true;
          o.start_camera_m = s3->start_camera;
          o.end_camera_m = s3->end_camera;
          if (s3->length_m() > 0.1) line_dirs.push_back({s3->direction(), s3->length_m()});
        }
      }
      if (camera_.has_distortion()) {
        for (Eigen::Vector2f* p : {&seg.start, &seg.end}) {
          const Eigen::Vector2d xd((p->x() - K.cx) / K.fx, (p->y() - K.cy) / K.fy);
          const Eigen::Vector2d xn = camera_.undistort(xd);
          *p = Eigen::Vector2f(static_cast<float>(K.fx * xn.x() + K.cx), static_cast<float>(K.fy * xn.y() + K.cy));
        }
      }
      o.start_px = seg.start.cast<double>();
      o.end_px = seg.end.cast<double>();
      o.coeffs = seg.line_coefficients().cast<double>();
      mf.lines.push_back(o);
    }
    mf.line_descriptors = f.lines.descriptors;
    stages->push_back({"lines", ms_since(t0)});
  }

  if (planes_ && f.has_depth) {
    t0 = thread_cpu_ms();
    planes::PlaneExtractionResult res = planes_->extract(depth);
    if (res.status == planes::PlaneExtractionStatus::kOk) f.planes = std::move(res.planes);
    const double min_var = options_.plane_min_sigma * options_.plane_min_sigma;
    for (const auto& p : f.planes) {
      map::PlaneObs o;
      o.normal_camera = p.normal;
      o.offset_m = p.d_m;
      o.centroid_camera_m = p.centroid_m;
      o.inliers = p.inlier_count;
      o.information = planes::information_minimal(p, min_var);
      mf.planes.push_back(o);
    }
    stages->push_back({"planes", ms_since(t0)});
  }

  if (options_.use_manhattan && (!f.planes.empty() || line_dirs.size() >= 2)) {
    t0 = thread_cpu_ms();
    const auto normals = planes::plane_normal_directions(f.planes);
    f.manhattan = planes::estimate_manhattan_frame(line_dirs, normals, options_.manhattan);
    if (f.manhattan) mf.R_camera_manhattan = f.manhattan->R_camera_manhattan;
    stages->push_back({"manhattan", ms_since(t0)});
  }

  if (black) f.issues |= kIssueBlackImage;
  if (!f.has_depth) f.issues |= kIssueNoDepth;
  return f;
}

}  // namespace slam::rgbd::internal
