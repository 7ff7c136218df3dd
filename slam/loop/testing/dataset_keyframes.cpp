#include "slam/loop/testing/dataset_keyframes.hpp"

#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <variant>

#include "slam/features/gray_image.hpp"
#include "slam/features/orb.hpp"
#include "slam/geometry/stamped_pose.hpp"
#include "slam/io/dataset.hpp"

namespace slam::loop::testing {

namespace {

double depth_at(const api::Image& depth, float x, float y) {
  if (depth.empty() || depth.format != api::PixelFormat::kDepthU16) return 0.0;
  const long u = std::lround(x);
  const long v = std::lround(y);
  if (u < 0 || v < 0 || u >= depth.width || v >= depth.height) return 0.0;
  std::uint16_t raw = 0;
  std::memcpy(&raw, depth.data->data() + static_cast<std::size_t>(v) * depth.step + 2 * static_cast<std::size_t>(u), 2);
  return raw / depth.depth_scale;
}

}  // namespace

api::CameraIntrinsics for_each_dataset_keyframe(const std::filesystem::path& dir, const DatasetKeyFrameOptions& options,
                                                const std::function<void(const DatasetKeyFrame&)>& on_keyframe) {
  io::DatasetPlayer player(dir);
  const auto truth = player.ground_truth(io::GroundTruthFrame::kCamera);
  if (!truth || truth->poses.empty()) throw std::runtime_error(dir.string() + ": no camera ground truth");
  features::OrbExtractor orb;
  features::GrayImage gray;
  std::size_t g = 0;
  int frame = -1;
  map::Id id = 0;
  while (auto sample = player.next()) {
    const auto* f = std::get_if<api::ImageFrame>(&*sample);
    if (!f) continue;
    ++frame;
    if (options.max_frames > 0 && frame >= options.max_frames) break;
    if (frame < options.offset || (frame - options.offset) % options.stride != 0) continue;
    DatasetKeyFrame out;
    out.frame = frame;
    const auto t0 = std::chrono::steady_clock::now();
    features::to_gray(f->color, &gray);
    const features::OrbFeatures orb_features = orb.extract(gray);
    out.orb_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    auto ff = std::make_shared<map::FrameFeatures>();
    for (const auto& kp : orb_features.keypoints) {
      map::KeyPointObs o;
      o.uv_px = kp.uv.cast<double>();
      o.octave = kp.octave;
      o.depth_m = depth_at(f->depth, kp.uv.x(), kp.uv.y());
      ff->points.push_back(o);
    }
    ff->point_descriptors = orb_features.descriptors;
    // The ground truth has a pose at every frame stamp (the simulator) or near it.
    while (g + 1 < truth->poses.size() && truth->poses[g].t < f->t) ++g;
    out.keyframe.id = id++;
    out.keyframe.t = f->t;
    out.keyframe.T_world_camera = geometry::to_isometry(truth->poses[g]);
    out.keyframe.features = std::move(ff);
    out.depth = f->depth;
    out.color = f->color;
    on_keyframe(out);
  }
  return player.calibration().camera;
}

}  // namespace slam::loop::testing
