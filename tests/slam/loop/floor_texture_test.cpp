// Floor-texture loops: bird's-eye patches of the simulator's sparse floor, their alignment, and
// what must not align (another place, a floor that repeats itself, a floor without texture)
// (docs/loop.md, "Floor-texture loops").

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>
#include <random>

#include "sim/render/scene_builder.hpp"
#include "slam/loop/floor_texture.hpp"
#include "slam/loop/geometric_loop_detector.hpp"
#include "slam/loop/loop_closer.hpp"
#include "slam/loop/pose_graph.hpp"
#include "sparse_views.hpp"

namespace slam::loop {
namespace {

using sim::render::SceneBuilder;
using sim::render::SurfaceStyle;
using namespace sparse_views;

Eigen::Isometry3d body(double x, double y, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  return T;
}

// The camera on the body at (0, 0, 0).
Eigen::Isometry3d body_camera() { return robot_camera(0.0, 0.0, 0.0); }

double yaw_of(const Eigen::Isometry3d& T) { return yaw_pitch_roll(T.linear()).x(); }

// A sparse-style room, 8 x 8 m, centred at the origin; with cabinet_ahead, a box 1 m ahead of
// the origin.
sim::render::Scene sparse_room(bool cabinet_ahead = false) {
  SceneBuilder b(SurfaceStyle::kSparse, 7);
  const Eigen::AlignedBox2d box(Eigen::Vector2d(-4, -4), Eigen::Vector2d(4, 4));
  b.add_ground(box);
  b.add_room(box, sim::render::RoomOptions{});
  const auto sides = b.material(sim::render::Role::kFurniture);
  if (cabinet_ahead) b.add_box(Eigen::Vector2d(1.0, 0.0), Eigen::Vector3d(0.3, 0.3, 0.6), 0.0, sides, sides, 0.0, "box");
  return b.take();
}

struct Renderer : ViewRenderer {
  FloorPatch patch(const sim::render::Scene& scene, const Eigen::Isometry3d& T_world_body, std::uint64_t seed,
                   bool with_depth = true) {
    const auto frame = render(scene, T_world_body * body_camera(), seed);
    return make_floor_patch(frame.color, with_depth ? frame.depth : api::Image{}, sim::default_camera_intrinsics(),
                            body_camera());
  }
};

TEST(FloorPatch, SamplesTheFloorAheadAndLeavesOutWhatStandsOnIt) {
  Renderer r;
  const FloorPatch open = r.patch(sparse_room(), body(0, 0, 0), 1);
  ASSERT_FALSE(open.empty());
  EXPECT_EQ(open.rows, 161);
  EXPECT_EQ(open.cols, 145);
  EXPECT_GT(open.floor_fraction, 0.85);
  // Unit variance over the floor cells, faded towards their edge; zero elsewhere.
  double sum2 = 0;
  int n = 0;
  for (std::size_t i = 0; i < open.values.size(); ++i) {
    if (open.valid[i]) {
      sum2 += open.value(i) * open.value(i);
      ++n;
    } else {
      EXPECT_EQ(open.value(i), 0.0f);
    }
  }
  EXPECT_GT(sum2 / n, 0.5);
  EXPECT_LE(sum2 / n, 1.0);
  EXPECT_GT(open.contrast, 0.1) << "the sparse floor's faint texture";

  // A box in the area: its cells are not floor (the depth says so); without depth they would be.
  const FloorPatch boxed = r.patch(sparse_room(true), body(0, 0, 0), 1);
  const FloorPatch boxed_no_depth = r.patch(sparse_room(true), body(0, 0, 0), 1, false);
  ASSERT_FALSE(boxed.empty());
  EXPECT_LT(boxed.floor_fraction, open.floor_fraction - 0.1);
  EXPECT_NEAR(boxed_no_depth.floor_fraction, open.floor_fraction, 0.01);

  // No image, another size, a depth format as colour: no patch, no error.
  EXPECT_TRUE(make_floor_patch(api::Image{}, api::Image{}, sim::default_camera_intrinsics(), body_camera()).empty());
  auto intrinsics = sim::default_camera_intrinsics();
  intrinsics.width = 320;
  const auto frame = r.render(sparse_room(), body_camera(), 1);
  EXPECT_TRUE(make_floor_patch(frame.color, frame.depth, intrinsics, body_camera()).empty());
  EXPECT_TRUE(make_floor_patch(frame.depth, api::Image{}, sim::default_camera_intrinsics(), body_camera()).empty());
  // A camera looking up sees no floor.
  Eigen::Isometry3d up = body_camera();
  up.linear() = up.linear() * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_TRUE(make_floor_patch(frame.color, api::Image{}, sim::default_camera_intrinsics(), up).empty());
}

// A room of another style: its floor's tiles (regular) or paving (outdoor) repeat within a
// patch.
sim::render::Scene room_of(SurfaceStyle style) {
  SceneBuilder b(style, 7);
  const Eigen::AlignedBox2d box(Eigen::Vector2d(-4, -4), Eigen::Vector2d(4, 4));
  b.add_ground(box);
  b.add_room(box, sim::render::RoomOptions{});
  return b.take();
}

TEST(FloorPatch, AFloorThatRepeatsItselfWithinThePatchIsMarkedAndNotKept) {
  Renderer r;
  const double limit = FloorAlignOptions{}.max_self_similarity;
  const FloorPatch sparse = r.patch(sparse_room(), body(0.2, 0.1, 0.3), 1);
  ASSERT_FALSE(sparse.empty());
  EXPECT_LT(sparse.self_similarity, 0.35) << "the sparse floor's speckle does not repeat within a patch";
  for (const SurfaceStyle style : {SurfaceStyle::kRegular, SurfaceStyle::kOutdoor}) {
    const FloorPatch tiled = r.patch(room_of(style), body(0.2, 0.1, 0.3), 1);
    ASSERT_FALSE(tiled.empty());
    EXPECT_GT(tiled.self_similarity, limit) << "style " << static_cast<int>(style);
    // The detector keeps no such patch: nothing to align, no loop from it.
    GeometricLoopDetector d(LoopDetectorOptions{}, GeometricLoopOptions{}, body_camera());
    d.process(0, api::Time::from_ns(0), body_camera(), nullptr, std::make_shared<const FloorPatch>(tiled));
    EXPECT_EQ(d.stored_floor_patches(), 0u);
    EXPECT_EQ(d.last_report().rejection, GeometricRejection::kNoCloud);
  }
  GeometricLoopDetector d(LoopDetectorOptions{}, GeometricLoopOptions{}, body_camera());
  d.process(0, api::Time::from_ns(0), body_camera(), nullptr, std::make_shared<const FloorPatch>(sparse));
  EXPECT_EQ(d.stored_floor_patches(), 1u);
}

TEST(FloorAlignment, RecoversAKnownOffsetOnTheSparseFloor) {
  Renderer r;
  const auto scene = sparse_room();
  const Eigen::Isometry3d T_world_match = body(0.3, -0.2, 0.1);
  const FloorPatch match = r.patch(scene, T_world_match, 11);
  struct Case {
    double dx, dy, dyaw;
  };
  // Behind, beside, turned: what a drifted return to a place gives (other pixel noise).
  for (const Case c : {Case{-0.12, 0.07, 0.035}, Case{0.10, -0.04, -0.03}, Case{-0.02, 0.01, 0.0}}) {
    const Eigen::Isometry3d truth = body(c.dx, c.dy, c.dyaw);
    const FloorPatch query = r.patch(scene, T_world_match * truth, 12);
    ASSERT_FALSE(query.empty());
    // Guessed 2 degrees off (the drift of the heading).
    const FloorAlignment a = align_floor_patches(query, match, c.dyaw + 0.035);
    EXPECT_TRUE(a.accepted) << c.dx << " " << c.dy << ": response " << a.response << " second "
                            << a.second_peak_ratio << " overlap " << a.overlap_fraction << " ncc " << a.correlation;
    const Eigen::Isometry3d err = truth.inverse() * a.T_match_query;
    EXPECT_LT(err.translation().norm(), 0.005) << err.translation().transpose();
    EXPECT_LT(std::abs(yaw_of(err)), 0.004);
    EXPECT_GT(a.response, FloorAlignOptions{}.min_response);
  }
}

TEST(FloorAlignment, AnotherPlaceOfTheSameFloorIsNotAccepted) {
  Renderer r;
  const auto scene = sparse_room();
  const FloorPatch match = r.patch(scene, body(0.0, 0.0, 0.0), 21);
  int accepted = 0;
  for (const Eigen::Isometry3d& other : {body(1.3, 0.6, 0.0), body(-1.1, -0.9, 0.02), body(0.6, 1.4, -0.03),
                                         body(0.0, 0.0, M_PI / 2)}) {
    const FloorPatch query = r.patch(scene, other, 22);
    ASSERT_FALSE(query.empty());
    const FloorAlignment a = align_floor_patches(query, match, 0.0);
    accepted += a.accepted ? 1 : 0;
    EXPECT_LT(a.correlation, FloorAlignOptions{}.min_correlation);
  }
  EXPECT_EQ(accepted, 0);
}

// A synthetic patch: band-limited noise (a floor's grain) or a tiled pattern.
FloorPatch synthetic(const std::function<float(int, int)>& value) {
  FloorPatch p;
  p.rows = 161;
  p.cols = 145;
  p.far_m = 1.4;
  p.half_width_m = 0.36;
  p.values.resize(static_cast<std::size_t>(p.rows) * p.cols);
  p.valid.assign(p.values.size(), 1);
  for (int r = 0; r < p.rows; ++r)
    for (int c = 0; c < p.cols; ++c) p.set_value(static_cast<std::size_t>(r) * p.cols + c, value(r, c));
  return p;
}

TEST(FloorAlignment, AFloorThatRepeatsItselfIsAmbiguous) {
  // Tiles every 30 cm (60 cells), the query 9 cm along: a shift a tile farther fits as well.
  const auto tiles = [](double offset_cells) {
    return [offset_cells](int r, int c) {
      const double u = std::fmod(c + 1000.0, 60.0), v = std::fmod(r + offset_cells + 1000.0, 60.0);
      return static_cast<float>((u < 2 || v < 2 ? 1.0 : 0.0) + 0.3 * std::sin(0.7 * u) * std::cos(0.5 * v));
    };
  };
  const FloorAlignment a = align_floor_patches(synthetic(tiles(18)), synthetic(tiles(0)), 0.0);
  EXPECT_GT(a.second_peak_ratio, FloorAlignOptions{}.max_second_peak_ratio);
  EXPECT_FALSE(a.accepted);
}

TEST(FloorAlignment, AFloorWithoutTextureIsNotAccepted) {
  // Pixel noise only: nothing the two views share.
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 1.0f);
  const auto white = [&](int, int) { return noise(rng); };
  const FloorPatch a = synthetic(white), b = synthetic(white);
  const FloorAlignment result = align_floor_patches(a, b, 0.0);
  EXPECT_FALSE(result.accepted);
  EXPECT_LT(result.response, FloorAlignOptions{}.min_response);
  // Empty or mismatched patches, a non-finite guess: not accepted, no error.
  EXPECT_FALSE(align_floor_patches(FloorPatch{}, b, 0.0).accepted);
  FloorPatch other = b;
  other.resolution_m = 0.01;
  EXPECT_FALSE(align_floor_patches(a, other, 0.0).accepted);
  FloorPatch short_values = b;
  short_values.values.resize(10);  // fewer values than rows x cols: refused, nothing read past them
  EXPECT_FALSE(align_floor_patches(a, short_values, 0.0).accepted);
  EXPECT_FALSE(align_floor_patches(short_values, a, 0.0).accepted);
  EXPECT_FALSE(align_floor_patches(a, a, std::nan("")).accepted);
  EXPECT_TRUE(align_floor_patches(a, a, 0.0).accepted) << "a patch against itself";
}

// --- in the geometric loop detector and the loop closer -----------------------------------------

// Keyframe 0 at `start`, 25 keyframes turned away (1 s apart), then the query seen from
// `truth` and tracked at `tracked` (body poses): floor-only views, no depth cloud with
// structure, so only the floor can tell.
struct FloorRevisit {
  std::optional<LoopCandidate> loop;
  GeometricLoopReport report;
};
FloorRevisit floor_revisit(const sim::render::Scene& scene, const Eigen::Isometry3d& start,
                           const Eigen::Isometry3d& truth, const Eigen::Isometry3d& tracked) {
  Renderer r;
  GeometricLoopDetector d(drift_rules(), GeometricLoopOptions{}, body_camera());
  const auto cloud_and_patch = [&](const Eigen::Isometry3d& T_world_body, std::uint64_t seed) {
    const auto f = r.render(scene, T_world_body * body_camera(), seed);
    return std::make_pair(std::make_shared<const DepthCloud>(make_depth_cloud(f.depth, sim::default_camera_intrinsics())),
                          std::make_shared<const FloorPatch>(make_floor_patch(
                              f.color, f.depth, sim::default_camera_intrinsics(), body_camera())));
  };
  const auto [c0, p0] = cloud_and_patch(start, 1);
  d.process(0, api::Time::from_ns(0), start * body_camera(), c0, p0);
  const Eigen::Isometry3d away = start * body(0.0, 0.0, M_PI);
  const auto [ca, pa] = cloud_and_patch(away, 2);
  for (int k = 1; k <= 25; ++k) {
    d.process(k, api::Time::from_ns(static_cast<std::int64_t>(k) * 1'000'000'000), away * body_camera(), ca, pa);
  }
  const auto [cq, pq] = cloud_and_patch(truth, 3);
  FloorRevisit out;
  out.loop = d.process(26, api::Time::from_ns(30'000'000'000), tracked * body_camera(), cq, pq);
  out.report = d.last_report();
  return out;
}

TEST(FloorTextureLoops, TheDetectorClosesAFloorOnlyRevisitWithTheMeasuredPose) {
  const auto scene = sparse_room();
  const Eigen::Isometry3d start = body(0.5, 0.8, 0.3);
  const Eigen::Isometry3d truth = start * body(-0.08, 0.05, -0.03);
  // Tracking drifted 0.15 m and 0.04 rad.
  const Eigen::Isometry3d tracked = body(0.1, -0.11, 0.04) * truth;
  const FloorRevisit run = floor_revisit(scene, start, truth, tracked);
  ASSERT_TRUE(run.loop) << "rejection " << static_cast<int>(run.report.rejection) << " best ncc "
                        << run.report.best_floor_correlation;
  EXPECT_EQ(run.loop->geometry, LoopGeometry::kFloorTexture);
  EXPECT_EQ(run.loop->match_id, 0);
  EXPECT_GE(run.report.floor_alignments, 1u);
  // The camera's relative pose (the loop's T_match_query is in camera frames).
  const Eigen::Isometry3d true_rel = (start * body_camera()).inverse() * (truth * body_camera());
  const Eigen::Isometry3d err = true_rel.inverse() * run.loop->T_match_query;
  EXPECT_LT(err.translation().norm(), 0.01);
  EXPECT_LT(Eigen::AngleAxisd(err.linear()).angle(), 0.005);
}

TEST(FloorTextureLoops, AnotherPlaceWithinTheDriftBoundIsRefused) {
  // Tracking says the robot is back at the start; it is 1 m to the side (another patch of the
  // same floor, sharing no cell with the start's): a candidate, but no loop.
  const auto scene = sparse_room();
  const Eigen::Isometry3d start = body(-1.0, 0.5, 0.0);
  const Eigen::Isometry3d truth = start * body(0.3, 1.0, 0.02);
  const FloorRevisit run = floor_revisit(scene, start, truth, start);
  EXPECT_FALSE(run.loop);
  EXPECT_EQ(run.report.rejection, GeometricRejection::kFloorMismatch);
  EXPECT_LT(run.report.best_floor_correlation, FloorAlignOptions{}.min_correlation);
}

// A short looped sequence on a bare sparse floor (run_circle: keyframes around a 0.9 m circle,
// an odometry that drifts; no ORB feature, no structure in the depth): the loop closer must
// close it by the floor's texture and give the drift back.
TEST(FloorTextureLoops, ALoopedSparseFloorSequenceClosesInTheLoopCloser) {
  api::Calibration calibration;
  calibration.camera = sim::default_camera_intrinsics();
  calibration.T_body_camera = body_camera();
  const LoopedRun run = run_circle(sparse_room(), calibration, true);
  const LoopCloserStats& st = run.stats;
  ASSERT_GE(st.floor_loops, 1u) << "alignments " << st.floor_alignments << " mismatch " << st.floor_mismatch
                                << " no-candidate " << st.geometric_no_candidate << " implausible "
                                << st.geometric_implausible;
  EXPECT_EQ(st.geometric_loops, 0u) << "the depth alone fixes no pose here";
  EXPECT_EQ(st.loops_accepted, st.floor_loops);
  EXPECT_EQ(st.floor_keyframes, run.truth.size());
  ASSERT_TRUE(run.last);
  EXPECT_EQ(run.last->cue, LoopCorrection::Cue::kFloor);
  expect_true_loop_that_corrects(run, 0.01, 0.005);
}

}  // namespace
}  // namespace slam::loop
