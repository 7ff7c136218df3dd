// Depth-geometry loops: point-to-plane ICP between simulated depth views, its conditioning on
// degenerate views, the geometric loop detector, and a sparse-style looped sequence through the
// loop closer (docs/loop.md, "Depth-geometry loops").

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "sim/render/scene_builder.hpp"
#include "slam/loop/depth_icp.hpp"
#include "slam/loop/geometric_loop_detector.hpp"
#include "slam/loop/loop_closer.hpp"
#include "sparse_views.hpp"

namespace slam::loop {
namespace {

using sim::render::SceneBuilder;
using sim::render::SurfaceStyle;
using namespace sparse_views;

// A sparse-style room, 5 x 5 m, centred at the origin.
SceneBuilder room() {
  SceneBuilder b(SurfaceStyle::kSparse, 7);
  const Eigen::AlignedBox2d box(Eigen::Vector2d(-2.5, -2.5), Eigen::Vector2d(2.5, 2.5));
  b.add_ground(box);
  b.add_room(box, sim::render::RoomOptions{});
  return b;
}

// Two plain cabinets standing diagonally ahead of a camera at the origin looking along +x:
// their faces, at 45 degrees to the view, and the floor fix every direction.
sim::render::Scene cabinets_scene() {
  SceneBuilder b = room();
  const auto sides = b.material(sim::render::Role::kFurniture);
  b.add_box(Eigen::Vector2d(1.05, 0.35), Eigen::Vector3d(0.4, 0.4, 0.9), M_PI / 4, sides, sides, 0.0, "left");
  b.add_box(Eigen::Vector2d(1.15, -0.4), Eigen::Vector3d(0.4, 0.4, 0.9), M_PI / 5, sides, sides, 0.0, "right");
  return b.take();
}

struct Renderer : ViewRenderer {
  DepthCloud cloud(const sim::render::Scene& scene, const Eigen::Isometry3d& T_world_camera, std::uint64_t seed) {
    return make_depth_cloud(render(scene, T_world_camera, seed).depth, sim::default_camera_intrinsics());
  }
};

Eigen::Isometry3d perturbation(double m, double rad) {
  Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
  D.linear() = Eigen::AngleAxisd(rad, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  D.translation() = Eigen::Vector3d(0.6, -0.7, 0.4).normalized() * m;
  return D;
}

TEST(DepthCloud, SamplesTheGridWithNormalsFacingTheCamera) {
  Renderer r;
  const auto scene = cabinets_scene();
  const Eigen::Isometry3d T = robot_camera(0.0, 0.0, 0.0);
  const DepthCloud c = r.cloud(scene, T, 1);
  ASSERT_GT(c.size(), 2000u);  // 64 x 48 cells, most with depth
  EXPECT_EQ(c.cols, 64);
  EXPECT_EQ(c.rows, 48);
  int floor_points = 0, floor_normals_up = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    EXPECT_LT(c.normals[i].cast<double>().dot(c.points[i].cast<double>()), 0.0);
    const Eigen::Vector3d p = T * c.points[i].cast<double>();
    if (p.z() < 0.01) {
      ++floor_points;
      floor_normals_up += (T.linear() * c.normals[i].cast<double>()).z() > 0.99 ? 1 : 0;
    }
  }
  EXPECT_GT(floor_points, 1000);
  EXPECT_GT(floor_normals_up, floor_points * 95 / 100);
  // No depth, another size or format: an empty cloud, no error.
  EXPECT_TRUE(make_depth_cloud(api::Image{}, sim::default_camera_intrinsics()).empty());
  api::Image small = r.render(scene, T, 1).depth;
  small.width = 320;
  EXPECT_TRUE(make_depth_cloud(small, sim::default_camera_intrinsics()).empty());
  api::Image mono = r.render(scene, T, 1).depth;
  mono.format = api::PixelFormat::kMono8;
  EXPECT_TRUE(make_depth_cloud(mono, sim::default_camera_intrinsics()).empty());
}

TEST(DepthIcp, RecoversAKnownRelativePoseBetweenTwoSimulatedViews) {
  Renderer r;
  const auto scene = cabinets_scene();
  // The query 12 cm to the side and behind, turned 6 degrees, 0.5 s later (other noise).
  const Eigen::Isometry3d T_world_target = robot_camera(0.0, 0.0, 0.0);
  const Eigen::Isometry3d T_world_source = robot_camera(-0.08, 0.09, 0.105);
  const DepthCloud target = r.cloud(scene, T_world_target, 11);
  const DepthCloud source = r.cloud(scene, T_world_source, 12);
  const Eigen::Isometry3d truth = T_world_target.inverse() * T_world_source;
  // Started 0.15 m and 0.08 rad off the truth (what a drifted odometry would give).
  const IcpResult icp = align_point_to_plane(source, target, truth * perturbation(0.15, 0.08));
  ASSERT_TRUE(icp.converged);
  const Eigen::Isometry3d err = truth.inverse() * icp.T_target_source;
  EXPECT_LT(err.translation().norm(), 0.01) << err.translation().transpose();
  EXPECT_LT(angle(err), 0.005);
  EXPECT_GT(icp.inlier_fraction, 0.6);
  EXPECT_LT(icp.rmse_m, 0.005);
  EXPECT_GT(icp.min_eigenvalue, GeometricLoopOptions{}.min_eigenvalue) << "the cabinets fix every direction";
}

TEST(DepthIcp, AFloorOnlyPairIsDegenerate) {
  Renderer r;
  const auto scene = cabinets_scene();
  // Facing the empty half of the room: floor only in view.
  const Eigen::Isometry3d T_world_target = robot_camera(0.0, 0.0, M_PI);
  const Eigen::Isometry3d T_world_source = robot_camera(0.05, 0.03, M_PI + 0.05);
  const DepthCloud target = r.cloud(scene, T_world_target, 21);
  const DepthCloud source = r.cloud(scene, T_world_source, 22);
  EXPECT_LT(target.structure_eigenvalue, 1e-3);
  const Eigen::Isometry3d truth = T_world_target.inverse() * T_world_source;
  const IcpResult icp = align_point_to_plane(source, target, truth * perturbation(0.1, 0.03));
  // It fits, perfectly well: the floor is a plane wherever the camera is.
  EXPECT_LT(icp.rmse_m, 0.005);
  EXPECT_GT(icp.inlier_fraction, 0.8);
  // But three directions (the slide, the turn about the normal) are free.
  EXPECT_LT(icp.min_eigenvalue, 1e-3);
  EXPECT_LT(icp.min_eigenvalue, GeometricLoopOptions{}.min_eigenvalue);
}

TEST(DepthIcp, AFloorAndOneWallLeaveTheSlideAlongTheWallFree) {
  Renderer r;
  SceneBuilder b = room();
  const auto scene = b.take();
  // Facing the east wall (x = 2.5) from 1.1 m: floor and the foot of one plain wall.
  const Eigen::Isometry3d T_world_target = robot_camera(1.4, 0.0, 0.0);
  const Eigen::Isometry3d T_world_source = robot_camera(1.35, 0.05, 0.03);
  const DepthCloud target = r.cloud(scene, T_world_target, 31);
  const DepthCloud source = r.cloud(scene, T_world_source, 32);
  const Eigen::Isometry3d truth = T_world_target.inverse() * T_world_source;
  const IcpResult icp = align_point_to_plane(source, target, truth * perturbation(0.05, 0.02));
  EXPECT_LT(icp.rmse_m, 0.005);
  EXPECT_LT(icp.min_eigenvalue, GeometricLoopOptions{}.min_eigenvalue);
  // The weakest direction is the translation along the wall-floor line (world y).
  const Eigen::Vector3d t_dir = T_world_target.linear() * icp.weakest_direction.tail<3>();
  EXPECT_GT(std::abs(t_dir.normalized().y()), 0.9) << t_dir.transpose();
}

TEST(DepthIcp, EmptyOrBadInputDoesNotConverge) {
  const DepthCloud empty;
  Renderer r;
  const DepthCloud c = r.cloud(cabinets_scene(), robot_camera(0, 0, 0), 1);
  EXPECT_FALSE(align_point_to_plane(empty, c, Eigen::Isometry3d::Identity()).converged);
  EXPECT_FALSE(align_point_to_plane(c, empty, Eigen::Isometry3d::Identity()).converged);
  Eigen::Isometry3d nan = Eigen::Isometry3d::Identity();
  nan.translation().x() = std::nan("");
  EXPECT_FALSE(align_point_to_plane(c, c, nan).converged);
  // Views that do not overlap at all: no convergence or too few inliers.
  const IcpResult far = align_point_to_plane(c, c, perturbation(3.0, 1.0));
  EXPECT_FALSE(far.converged && far.inliers >= GeometricLoopOptions{}.min_inliers);
}

// --- the detector ---------------------------------------------------------------------------

struct DetectorRun {
  std::optional<LoopCandidate> loop;
  GeometricLoopReport report;
  std::size_t stored = 0;  // clouds kept
};

// Keyframe 0 at the start, 25 keyframes elsewhere (floor-only views, 1 s apart), then the
// query back at the start at `tracked` (its tracked pose) seen from `truth`.
DetectorRun revisit(const sim::render::Scene& scene, const Eigen::Isometry3d& start, const Eigen::Isometry3d& truth,
                    const Eigen::Isometry3d& tracked, double query_t_s = 30.0,
                    const LoopDetectorOptions& rules = drift_rules()) {
  Renderer r;
  GeometricLoopDetector d(rules);
  d.process(0, api::Time::from_ns(0), start, std::make_shared<const DepthCloud>(r.cloud(scene, start, 1)));
  const Eigen::Isometry3d away = robot_camera(0.0, 0.0, M_PI);
  const auto away_cloud = std::make_shared<const DepthCloud>(r.cloud(scene, away, 2));
  for (int k = 1; k <= 25; ++k) {
    d.process(k, api::Time::from_ns(static_cast<std::int64_t>(k) * 1'000'000'000), away, away_cloud);
  }
  DetectorRun out;
  out.loop = d.process(26, api::Time::from_ns(static_cast<std::int64_t>(query_t_s * 1e9)), tracked,
                       std::make_shared<const DepthCloud>(r.cloud(scene, truth, 3)));
  out.report = d.last_report();
  out.stored = d.stored();
  return out;
}

TEST(GeometricLoopDetector, AcceptsAWellConditionedRevisitWithTheMeasuredPose) {
  const auto scene = cabinets_scene();
  const Eigen::Isometry3d start = robot_camera(0.0, 0.0, 0.0);
  const Eigen::Isometry3d truth = robot_camera(0.06, -0.05, -0.04);
  // Tracking drifted 0.2 m and 0.05 rad.
  const Eigen::Isometry3d tracked = perturbation(0.2, 0.05) * truth;
  const DetectorRun run = revisit(scene, start, truth, tracked);
  ASSERT_TRUE(run.loop) << "rejection " << static_cast<int>(run.report.rejection);
  EXPECT_EQ(run.stored, 2u) << "the floor-only keyframes are not kept";
  EXPECT_EQ(run.loop->geometry, LoopGeometry::kDepthIcp);
  EXPECT_EQ(run.loop->match_id, 0);
  const Eigen::Isometry3d err = (start.inverse() * truth).inverse() * run.loop->T_match_query;
  EXPECT_LT(err.translation().norm(), 0.01);
  EXPECT_LT(angle(err), 0.005);
}

TEST(GeometricLoopDetector, RefusesFloorOnlyNearInTimeAndBeyondTheDriftBound) {
  const auto scene = cabinets_scene();
  {
    // Floor only at the revisit: no cloud worth keeping, no loop.
    const Eigen::Isometry3d start = robot_camera(0.0, 0.0, M_PI / 2);
    const DetectorRun run = revisit(scene, start, start, perturbation(0.1, 0.02) * start);
    EXPECT_FALSE(run.loop);
    EXPECT_EQ(run.report.rejection, GeometricRejection::kNoCloud);
    EXPECT_EQ(run.stored, 0u);
  }
  const Eigen::Isometry3d start = robot_camera(0.0, 0.0, 0.0);
  {
    // 5 s after the start: near in time, not a loop.
    const DetectorRun run = revisit(scene, start, start, start, 5.0);
    EXPECT_FALSE(run.loop);
    EXPECT_EQ(run.report.rejection, GeometricRejection::kNoCandidate);
  }
  {
    // Tracking says the camera is 0.6 m away: beyond the bound (0.3 m + 1% of ~0 m path),
    // not a candidate.
    Eigen::Isometry3d tracked = start;
    tracked.translation() += Eigen::Vector3d(0.0, 0.6, 0.0);
    const DetectorRun run = revisit(scene, start, start, tracked);
    EXPECT_FALSE(run.loop);
    EXPECT_EQ(run.report.rejection, GeometricRejection::kNoCandidate);
  }
  {
    // Tracking 0.25 m off the truth, 0.15 m from the start: a candidate, and ICP finds the
    // place; with the bound at 0.3 m the loop is accepted, at 0.2 m the correction it asks for
    // (0.25 m) is beyond it.
    const Eigen::Isometry3d truth = robot_camera(0.0, -0.1, 0.0);
    Eigen::Isometry3d tracked = truth;
    tracked.translation() += Eigen::Vector3d(0.0, 0.25, 0.0);
    const DetectorRun within = revisit(scene, start, truth, tracked);
    EXPECT_TRUE(within.loop) << "rejection " << static_cast<int>(within.report.rejection);
    LoopDetectorOptions tight = drift_rules();
    tight.max_correction_floor_m = 0.2;
    const DetectorRun beyond = revisit(scene, start, truth, tracked, 30.0, tight);
    EXPECT_FALSE(beyond.loop);
    EXPECT_EQ(beyond.report.rejection, GeometricRejection::kImplausible);
  }
}

TEST(GeometricLoopDetector, BadOptionsAndIdsAreErrors) {
  GeometricLoopOptions bad;
  bad.min_inlier_fraction = 2.0;
  EXPECT_THROW(GeometricLoopDetector(drift_rules(), bad), std::invalid_argument);
  GeometricLoopDetector d(drift_rules());
  d.process(5, api::Time::from_ns(0), Eigen::Isometry3d::Identity(), nullptr);
  EXPECT_EQ(d.last_report().rejection, GeometricRejection::kNoCloud);
  EXPECT_THROW(d.process(5, api::Time::from_ns(1), Eigen::Isometry3d::Identity(), nullptr), std::invalid_argument);
}

// --- through the loop closer ---------------------------------------------------------------

// A short sparse-style looped sequence (run_circle: keyframes around a 0.9 m circle, an
// odometry that drifts, no ORB feature at all) that starts and ends in front of the cabinets
// (the start keyframe and the last three see them), with the depth images only.
TEST(GeometricLoopsInTheLoopCloser, ALoopedSparseSequenceClosesByDepthGeometry) {
  api::Calibration calibration;
  calibration.camera = sim::default_camera_intrinsics();
  calibration.T_body_camera = Eigen::Isometry3d::Identity();  // keyframe poses are camera poses
  const LoopedRun run = run_circle(cabinets_scene(), calibration, false);
  const LoopCloserStats& st = run.stats;
  ASSERT_GE(st.geometric_loops, 1u) << "no-cloud " << st.geometric_no_cloud << " no-candidate "
                                    << st.geometric_no_candidate << " icp " << st.geometric_icp_failed
                                    << " degenerate " << st.geometric_degenerate << " implausible "
                                    << st.geometric_implausible;
  EXPECT_EQ(st.loops_accepted, st.geometric_loops);  // counted as loops too
  EXPECT_LT(st.geometric_keyframes, run.truth.size());  // the floor-only views are not kept
  ASSERT_TRUE(run.last);
  EXPECT_EQ(run.last->cue, LoopCorrection::Cue::kDepth);
  // The measured pose is the true one (a false loop is > 0.3 m / 0.1 rad off).
  expect_true_loop_that_corrects(run, 0.02, 0.01);
  EXPECT_GT(st.geometric_max_ms, 0.0);
}

}  // namespace
}  // namespace slam::loop
