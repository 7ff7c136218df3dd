#pragma once
// Rendered views of the simulator's sparse style for the tests of the geometric loop cues
// (depth_icp_test.cpp, floor_texture_test.cpp): the sparse scenarios' camera, a renderer, the
// loop closer's drift rules, and a short looped sequence through the LoopCloser.

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "sim/recorder.hpp"
#include "sim/render/renderer.hpp"
#include "slam/loop/loop_closer.hpp"

namespace slam::loop::sparse_views {

// The sparse scenarios' camera: 0.55 m up, 42 deg below the horizontal.
constexpr double kCameraHeightM = 0.55;
constexpr double kTiltRad = 42.0 * M_PI / 180.0;

inline Eigen::Isometry3d to_isometry(const geometry::SE3& T) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = T.rotation();
  out.translation() = T.translation();
  return out;
}
inline geometry::SE3 to_se3(const Eigen::Isometry3d& T) {
  return geometry::SE3(Eigen::Quaterniond(T.linear()), T.translation());
}

// The camera of a robot at (x, y) heading yaw.
inline Eigen::Isometry3d robot_camera(double x, double y, double yaw) {
  return to_isometry(sim::render::robot_camera_pose(Eigen::Vector2d(x, y), yaw, kCameraHeightM, kTiltRad));
}

inline double angle(const Eigen::Isometry3d& T) { return Eigen::AngleAxisd(T.linear()).angle(); }

// The loop detector's drift rules as the loop closer sets them.
inline LoopDetectorOptions drift_rules() {
  LoopDetectorOptions o;
  o.max_correction_cap_m = 0.5;
  return o;
}

struct ViewRenderer {
  ViewRenderer() : renderer([] {
                     sim::render::RenderOptions o;
                     o.intrinsics = sim::default_camera_intrinsics();
                     return o;
                   }()) {}
  sim::render::RenderedFrame render(const sim::render::Scene& scene, const Eigen::Isometry3d& T_world_camera,
                                    std::uint64_t seed) {
    return renderer.render(scene, api::Time::from_ns(0), to_se3(T_world_camera), seed);
  }
  sim::render::Renderer renderer;
};

// A short looped sequence: keyframes 1 s apart around a 0.9 m circle in `scene` (started at the
// origin heading +x), then three standing back at the start with a few millimetres of jitter,
// with an odometry that drifts 4 mm / 3 mm and 2 mrad per keyframe. The keyframes come as OMFF
// hands them over on a textureless floor: no ORB feature at all, the depth image (and, with
// `with_color`, the colour image) beside them.
struct LoopedRun {
  LoopCloserStats stats;
  std::shared_ptr<const LoopCorrection> last;
  std::vector<Eigen::Isometry3d> truth, drifted;
  std::vector<api::Time> stamps;
};
inline LoopedRun run_circle(const sim::render::Scene& scene, const api::Calibration& calibration, bool with_color) {
  ViewRenderer r;
  LoopCloserOptions o;
  o.synchronous = true;
  LoopCloser closer(shared_default_vocabulary(), calibration, o);
  LoopedRun run;
  constexpr int kAround = 30;
  for (int k = 0; k < kAround + 3; ++k) {
    const double a = 2.0 * M_PI * std::min(k, kAround) / kAround;
    const double jitter = k > kAround ? 0.004 * (k - kAround) : 0.0;
    const Eigen::Isometry3d T = robot_camera(0.9 * std::sin(a) + jitter, 0.9 - 0.9 * std::cos(a), a);
    Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
    D.linear() = Eigen::AngleAxisd(0.002 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    D.translation() = Eigen::Vector3d(0.004 * k, -0.003 * k, 0.0);
    const auto frame = r.render(scene, T, 100 + static_cast<std::uint64_t>(k));
    LoopKeyFrameInput in;
    in.t = api::Time::from_ns(static_cast<std::int64_t>(k + 1) * 1'000'000'000);
    in.T_world_camera = D * T;
    in.features = std::make_shared<map::FrameFeatures>();  // textureless: nothing for ORB
    in.image.t = in.t;
    in.image.depth = frame.depth;
    if (with_color) in.image.color = frame.color;
    run.truth.push_back(T);
    run.drifted.push_back(in.T_world_camera);
    run.stamps.push_back(in.t);
    closer.add_keyframe(std::move(in));
    if (auto c = closer.take_correction()) run.last = c;
  }
  closer.finish();
  run.stats = closer.stats();
  return run;
}

// The last correction measured the true relative pose (within max_m / max_rad) and moved the
// end of the loop clearly towards the truth.
inline void expect_true_loop_that_corrects(const LoopedRun& run, double max_m, double max_rad) {
  ASSERT_TRUE(run.last);
  EXPECT_EQ(run.last->kind, LoopCorrection::Kind::kLoop);
  const auto at = [&](api::Time t) {
    for (std::size_t i = 0; i < run.stamps.size(); ++i) {
      if (run.stamps[i] == t) return run.truth[i];
    }
    ADD_FAILURE() << "no keyframe at " << t.to_string();
    return Eigen::Isometry3d::Identity();
  };
  const Eigen::Isometry3d err = (at(run.last->match_t).inverse() * at(run.last->t)).inverse() * run.last->T_match_camera;
  EXPECT_LT(err.translation().norm(), max_m);
  EXPECT_LT(angle(err), max_rad);
  const std::size_t end = run.truth.size() - 1;
  const Eigen::Isometry3d corrected =
      apply_loop_correction(*run.last, run.stamps[end], run.drifted[end], Eigen::Isometry3d::Identity());
  const double before = (run.drifted[end].translation() - run.truth[end].translation()).norm();
  const double after = (corrected.translation() - run.truth[end].translation()).norm();
  // (How much of the drift the graph gives back is the pose graph's business: with its 1 cm /
  // 2 mrad sequential edges to 4 neighbours against one loop edge, a drift this steady is only
  // partly undone; the test asks for a clear improvement.)
  EXPECT_GT(before, 0.1);
  EXPECT_LT(after, 0.9 * before) << "end position error " << after << " m with the loop, " << before << " without";
}

}  // namespace slam::loop::sparse_views
