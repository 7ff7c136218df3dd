// loop_bench: what loop closure costs and finds.
//
//   loop_bench vocab [--vocab FILE]            vocabulary load time (median of 5)
//   loop_bench place --dataset DIR [--vocab FILE] [--stride N] [--offset N] [--max-frames N]
//       keyframes every N-th frame from --offset (default 10 from 5: none of them is a frame
//       vocab_train took, which are every 30th from 0): ORB, BowVector and query time per
//       keyframe, and for the keyframes that revisit a place seen more than 10 s earlier (true
//       camera within 0.5 m and 20 deg), whether the best candidate is such a place.
//   loop_bench detect --dataset DIR [--vocab FILE] [--stride N] [--offset N] [--max-frames N]
//                     [--yaw-drift RAD] [--plausibility on|off] [--depth on|off]
//       the LoopDetector over the same keyframes (ORB with depth, true poses): loops accepted,
//       how many are true (the PnP pose within 5 cm / 2 deg of the truth and the cameras within
//       1.5 m), process() time per keyframe, and what a relocalize() call costs. --yaw-drift RAD hands the detector "tracked" poses
//       that drift: the truth turned about the world z axis by RAD per keyframe (default 0).
//       --plausibility off disables the detector's drift plausibility check (to see what PnP
//       alone accepts). --depth off drops the depth of every keypoint (the essential-matrix path
//       with tracking's scale decides then).
//   loop_bench correct --dataset DIR [--drift-per-m RAD] [--scale S] [--stride N] [--offset N]
//       detection and the pose graph end to end on a simulated odometry: the true keyframe poses
//       with a heading error growing by RAD per metre travelled (default 0.005) and the steps
//       scaled by S (default 1.005); the loops the detector accepts become loop edges; keyframe
//       position RMSE against the truth before and after the graph (no alignment: keyframe 0
//       is exact and held)
//   loop_bench alias --dataset DIR [--stride N] [--offset N] [--scale S] [--plausibility on|off]
//       perceptual aliasing (made for in_alias, identical rooms 3.6 m apart): the detector over
//       the keyframes with the simulated odometry of `correct` at heading drifts of 0, 0.002,
//       0.005, 0.01, 0.02, 0.05, 0.1 and 0.2 rad/m (one row each): loops accepted, true (the measured
//       relative pose within 0.3 m and 0.1 rad of the truth) and false, the false ones between
//       places > 1.8 m apart (half the room pitch), refused as implausible,
//       and how far the odometry is off where the loops are looked for; then the tolerance
//       window: the true poses with the second half of the run shifted by 0.3 ... 3.6 m along x;
//       and relocalize() of the second half's keyframes in a map of the first half (right/wrong)
//   loop_bench graph [--nodes N] [--huber S]  4-DoF pose graph solve time on a drifted loop
//   loop_bench geometry --dataset DIR [--stride N] [--offset N] [--drift-per-m RAD] [--scale S]
//       the depth-geometry cue (docs/loop.md "Depth-geometry loops") over the keyframes: each
//       keyframe's depth cloud (time, structure eigenvalue percentiles, how many have the
//       structure the detector keeps), the true revisits (cameras > 10 s apart within 0.5 m and
//       0.5 rad) and how many of them have structure at both ends, then the
//       GeometricLoopDetector with the simulated odometry of `correct` (drift 0 and scale 1:
//       the truth): loops accepted, false ones (measured pose > 0.3 m or 0.1 rad off the
//       truth), rejections, and the time per keyframe (cloud + candidates + ICP)
//   loop_bench floor --dataset DIR [--stride N] [--offset N] [--max-pairs N] [--min-overlap F]
//       the floor-texture cue (docs/loop.md "Floor-texture loops"): each keyframe's floor patch
//       (time, contrast, how many keyframes have one), then align_floor_patches() over pairs of
//       keyframes > 10 s apart whose cameras look within 0.5 rad of each other, by how far
//       apart the bodies truly are (< 0.3 m: the same place; 0.3-0.8 m: the patches still
//       overlap; 0.8-3 m: another place), each from the true heading 2 deg off (tracking's
//       drift): accepted, right (the measured pose within 2 cm and 0.02 rad of the truth),
//       wrong, and the time per alignment. At most N pairs per class (default 150), spread
//       over the run. --min-overlap: the alignment's FloorAlignOptions::min_overlap_fraction.
//
// Figures go to bench/RESULTS.md.

#include <algorithm>
#include <array>
#include <memory>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "slam/io/dataset.hpp"
#include "slam/loop/depth_icp.hpp"
#include "slam/loop/floor_texture.hpp"
#include "slam/loop/geometric_loop_detector.hpp"
#include "slam/loop/keyframe_database.hpp"
#include "slam/loop/loop_detector.hpp"
#include "slam/loop/pose_graph.hpp"
#include "slam/loop/testing/dataset_keyframes.hpp"
#include "slam/loop/vocabulary.hpp"

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::lround(p * static_cast<double>(v.size() - 1)));
  return v[i];
}

struct Args {
  std::string mode;
  std::filesystem::path vocab = slam::loop::default_vocabulary_path();
  std::filesystem::path dataset;
  int stride = 10, offset = 5, max_frames = 0, nodes = 500;
  double huber = -1.0;  // graph: loop Huber threshold (sigmas); < 0: the default
  double yaw_drift = 0.0;  // detect: heading drift of the "tracked" poses per keyframe (rad)
  bool plausibility = true;  // detect: the drift plausibility check (--plausibility off)
  bool depth = true;  // detect, alias: --depth off drops every keypoint's depth (verification without depth)
  double drift_per_m = 0.005, scale = 1.005;  // correct: the simulated odometry's errors
  int max_pairs = 150;  // floor: pairs aligned per distance class
  double min_overlap = -1.0;  // floor: FloorAlignOptions::min_overlap_fraction; < 0: the default
};

Args parse(int argc, char** argv) {
  if (argc < 2) throw std::invalid_argument("usage: loop_bench vocab|place|detect|correct|alias|graph|geometry|floor [options]");
  Args a;
  a.mode = argv[1];
  for (int i = 2; i < argc; ++i) {
    const std::string_view arg = argv[i];
    if (i + 1 >= argc) throw std::invalid_argument(std::string(arg) + " needs a value");
    const char* v = argv[++i];
    if (arg == "--vocab") a.vocab = v;
    else if (arg == "--dataset") a.dataset = v;
    else if (arg == "--stride") a.stride = std::max(1, std::stoi(v));
    else if (arg == "--offset") a.offset = std::max(0, std::stoi(v));
    else if (arg == "--max-frames") a.max_frames = std::stoi(v);
    else if (arg == "--nodes") a.nodes = std::max(8, std::stoi(v));
    else if (arg == "--huber") a.huber = std::stod(v);
    else if (arg == "--yaw-drift") a.yaw_drift = std::stod(v);
    else if (arg == "--plausibility") a.plausibility = std::string_view(v) != "off";
    else if (arg == "--depth") a.depth = std::string_view(v) != "off";
    else if (arg == "--drift-per-m") a.drift_per_m = std::stod(v);
    else if (arg == "--scale") a.scale = std::stod(v);
    else if (arg == "--max-pairs") a.max_pairs = std::max(1, std::stoi(v));
    else if (arg == "--min-overlap") a.min_overlap = std::stod(v);
    else throw std::invalid_argument("unknown option " + std::string(arg));
  }
  return a;
}

// The keyframe as it is, or (--depth off) with no depth at any keypoint.
slam::loop::LoopKeyFrame with_depth(const Args& a, slam::loop::LoopKeyFrame kf) {
  if (a.depth || !kf.features) return kf;
  auto f = std::make_shared<slam::map::FrameFeatures>(*kf.features);
  for (auto& p : f->points) p.depth_m = 0.0;
  kf.features = std::move(f);
  return kf;
}

int bench_vocab(const Args& a) {
  std::vector<double> ms;
  std::size_t words = 0;
  for (int i = 0; i < 5; ++i) {
    const auto t0 = Clock::now();
    const auto v = slam::loop::Vocabulary::load(a.vocab);
    ms.push_back(ms_since(t0));
    words = v.size();
  }
  std::printf("vocabulary %s: %zu words, %ju bytes; load median %.1f ms, max %.1f ms (5 loads)\n",
              a.vocab.string().c_str(), words, static_cast<std::uintmax_t>(std::filesystem::file_size(a.vocab)),
              percentile(ms, 0.5), percentile(ms, 1.0));
  return 0;
}

slam::loop::testing::DatasetKeyFrameOptions keyframe_options(const Args& a) {
  slam::loop::testing::DatasetKeyFrameOptions o;
  o.offset = a.offset;
  o.stride = a.stride;
  o.max_frames = a.max_frames;
  return o;
}

int bench_place(const Args& a) {
  const auto vocabulary = slam::loop::Vocabulary::load(a.vocab);
  slam::loop::KeyFrameDatabaseOptions dbo;  // the defaults: 20 ids, 10 s
  dbo.min_id_gap = 0;                       // the time gap rules here
  slam::loop::KeyFrameDatabase db(dbo);
  std::vector<slam::loop::LoopKeyFrame> keyframes;
  std::vector<double> orb_ms, bow_ms, query_ms;
  int revisits = 0, found = 0, wrong_elsewhere = 0;
  std::vector<double> true_scores, false_scores;  // best candidate's score, by correctness
  auto near = [](const Eigen::Isometry3d& x, const Eigen::Isometry3d& y) {
    const Eigen::Isometry3d d = x.inverse() * y;
    return d.translation().norm() < 0.5 && Eigen::AngleAxisd(d.linear()).angle() < 20.0 * M_PI / 180.0;
  };
  slam::loop::testing::for_each_dataset_keyframe(a.dataset, keyframe_options(a), [&](const auto& k) {
    const slam::loop::LoopKeyFrame& kf = k.keyframe;
    orb_ms.push_back(k.orb_ms);
    auto t0 = Clock::now();
    auto bow = vocabulary.transform(kf.features->point_descriptors);
    bow_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    const auto candidates = db.query(bow, kf.id, kf.t);
    query_ms.push_back(ms_since(t0));

    bool revisit = false;
    for (const auto& old : keyframes) {
      if (std::abs(api::seconds_between(kf.t, old.t)) >= dbo.min_time_gap_s && near(kf.T_world_camera, old.T_world_camera)) {
        revisit = true;
      }
    }
    if (!candidates.empty()) {
      const auto& best = keyframes[static_cast<std::size_t>(candidates.front().id)];
      const bool correct = near(kf.T_world_camera, best.T_world_camera);
      (correct ? true_scores : false_scores).push_back(candidates.front().score);
      if (revisit && correct) ++found;
      if (!correct) ++wrong_elsewhere;
    }
    if (revisit) ++revisits;
    db.add(kf.id, kf.t, std::move(bow));
    keyframes.push_back(kf);
  });
  std::printf("place %s (%s): %zu keyframes (every %d frames from %d)\n", a.dataset.filename().string().c_str(),
              a.vocab.filename().string().c_str(), keyframes.size(), a.stride, a.offset);
  std::printf("  ORB median %.1f ms, p99 %.1f; BowVector median %.2f ms, p99 %.2f; query median %.3f ms, p99 %.3f "
              "(database up to %zu keyframes)\n",
              percentile(orb_ms, 0.5), percentile(orb_ms, 0.99), percentile(bow_ms, 0.5), percentile(bow_ms, 0.99),
              percentile(query_ms, 0.5), percentile(query_ms, 0.99), keyframes.size());
  std::printf("  revisits (a keyframe > %.0f s older within 0.5 m, 20 deg): %d; best candidate right: %d\n",
              dbo.min_time_gap_s, revisits, found);
  std::printf("  best candidate elsewhere (no revisit or a wrong one): %d; its score median %.3f, max %.3f; right "
              "ones' score median %.3f, min %.3f\n",
              wrong_elsewhere, percentile(false_scores, 0.5), percentile(false_scores, 1.0),
              percentile(true_scores, 0.5), percentile(true_scores, 0.0));
  return 0;
}

int bench_detect(const Args& a) {
  auto vocabulary = std::make_shared<const slam::loop::Vocabulary>(slam::loop::Vocabulary::load(a.vocab));
  std::vector<Eigen::Isometry3d> poses;  // true, by keyframe id
  std::vector<double> process_ms, relocalize_ms;
  int loops = 0, true_loops = 0, relocalized = 0, essential = 0;
  double worst_translation = 0.0;
  std::array<int, 6> rejections{};  // by LoopRejection
  slam::loop::LoopDetectorOptions dopt;
  if (!a.plausibility) dopt.max_correction_floor_m = dopt.max_rotation_correction_rad = 1e9;
  slam::loop::LoopDetector detector(vocabulary, slam::io::DatasetPlayer(a.dataset).calibration().camera, dopt);
  slam::loop::testing::for_each_dataset_keyframe(a.dataset, keyframe_options(a), [&](const auto& k) {
    slam::loop::LoopKeyFrame kf = with_depth(a, k.keyframe);
    poses.push_back(kf.T_world_camera);
    kf.T_world_camera =
        Eigen::Isometry3d(Eigen::AngleAxisd(a.yaw_drift * static_cast<double>(kf.id), Eigen::Vector3d::UnitZ())) *
        kf.T_world_camera;
    // What a relocalization attempt costs here (it finds the previous keyframes, nothing excluded).
    auto t0 = Clock::now();
    relocalized += detector.relocalize(kf).has_value();
    relocalize_ms.push_back(ms_since(t0));
    t0 = Clock::now();
    const auto loop = detector.process(kf);
    process_ms.push_back(ms_since(t0));
    ++rejections[static_cast<std::size_t>(detector.last_rejection())];
    if (!loop) return;
    ++loops;
    essential += loop->geometry != slam::loop::LoopGeometry::kPnP;
    const Eigen::Isometry3d T_rel = poses[static_cast<std::size_t>(loop->match_id)].inverse() * poses.back();
    const Eigen::Isometry3d error = T_rel.inverse() * loop->T_match_query;
    const bool ok = error.translation().norm() < 0.05 && Eigen::AngleAxisd(error.linear()).angle() < 2.0 * M_PI / 180.0 &&
                    T_rel.translation().norm() < 1.5;
    true_loops += ok;
    worst_translation = std::max(worst_translation, error.translation().norm());
    std::printf("  loop: keyframe %ld (frame %d) -> %ld, score %.3f, %d matches, %d inliers, cameras %.2f m apart, "
                "PnP error %.4f m%s\n",
                static_cast<long>(kf.id), k.frame, static_cast<long>(loop->match_id), loop->score, loop->matches,
                loop->inliers, T_rel.translation().norm(), error.translation().norm(), ok ? "" : "  FALSE");
  });
  std::printf("detect %s: %zu keyframes (every %d frames from %d, yaw drift %g rad/keyframe): %d loops accepted, "
              "%d true, %d false; worst PnP error %.4f m; process() median %.1f ms, p99 %.1f ms\n",
              a.dataset.filename().string().c_str(), poses.size(), a.stride, a.offset, a.yaw_drift, loops, true_loops,
              loops - true_loops, worst_translation, percentile(process_ms, 0.5), percentile(process_ms, 0.99));
  std::printf("  depth %s: %d of the loops verified by the essential matrix\n", a.depth ? "on" : "off", essential);
  std::printf("  keyframes by outcome: loop %d, no candidate %d, not consistent %d, too few matches %d, geometry %d, "
              "implausible %d\n",
              rejections[0], rejections[1], rejections[2], rejections[3], rejections[4], rejections[5]);
  std::printf("  relocalize() against the keyframes before: %d of %zu found, median %.1f ms, p99 %.1f ms\n", relocalized,
              poses.size(), percentile(relocalize_ms, 0.5), percentile(relocalize_ms, 0.99));
  return 0;
}

int bench_correct(const Args& a) {
  auto vocabulary = std::make_shared<const slam::loop::Vocabulary>(slam::loop::Vocabulary::load(a.vocab));
  slam::loop::LoopDetector detector(vocabulary, slam::io::DatasetPlayer(a.dataset).calibration().camera);
  std::vector<Eigen::Isometry3d> truth, odom;
  std::vector<slam::loop::PoseGraphEdge> loops;
  int false_loops = 0;
  double heading_error = 0.0;
  slam::loop::testing::for_each_dataset_keyframe(a.dataset, keyframe_options(a), [&](const auto& k) {
    slam::loop::LoopKeyFrame kf = k.keyframe;
    truth.push_back(kf.T_world_camera);
    Eigen::Isometry3d T = kf.T_world_camera;
    if (odom.empty()) {
      odom.push_back(T);
    } else {
      const Eigen::Vector3d step = truth.back().translation() - truth[truth.size() - 2].translation();
      heading_error += a.drift_per_m * step.norm();
      const Eigen::AngleAxisd Rz(heading_error, Eigen::Vector3d::UnitZ());
      T.linear() = Rz * kf.T_world_camera.linear();
      T.translation() = odom.back().translation() + Rz * (a.scale * step);
      odom.push_back(T);
    }
    kf.T_world_camera = T;
    if (const auto loop = detector.process(kf)) {
      loops.push_back({static_cast<std::size_t>(loop->match_id), static_cast<std::size_t>(kf.id), loop->T_match_query,
                       slam::loop::EdgeKind::kLoop});
      const Eigen::Isometry3d T_rel = truth[static_cast<std::size_t>(loop->match_id)].inverse() * truth.back();
      const double error_m = (T_rel.inverse() * loop->T_match_query).translation().norm();
      false_loops += error_m > 0.05;
      std::printf("  loop: keyframe %ld -> %ld, PnP error %.4f m, odometry off by %.2f m here%s\n",
                  static_cast<long>(kf.id), static_cast<long>(loop->match_id), error_m,
                  (odom.back().translation() - truth.back().translation()).norm(), error_m > 0.05 ? "  FALSE" : "");
    }
  });
  auto edges = slam::loop::sequential_edges(odom, 4);
  edges.insert(edges.end(), loops.begin(), loops.end());
  const auto t0 = Clock::now();
  const auto r = slam::loop::optimize_pose_graph(odom, edges);
  const double solve_ms = ms_since(t0);
  auto rmse = [&](const std::vector<Eigen::Isometry3d>& p) {
    double sum = 0.0;
    for (std::size_t k = 0; k < p.size(); ++k) sum += (p[k].translation() - truth[k].translation()).squaredNorm();
    return std::sqrt(sum / static_cast<double>(p.size()));
  };
  std::printf("correct %s: %zu keyframes, odometry heading drift %g rad/m, scale %g: %zu loops (%d false); keyframe "
              "position RMSE %.3f m -> %.3f m (%.0f%% lower), end point %.3f -> %.3f m; graph %.1f ms, %d iterations\n",
              a.dataset.filename().string().c_str(), truth.size(), a.drift_per_m, a.scale, loops.size(), false_loops, rmse(odom),
              rmse(r.T_world_body), 100.0 * (1.0 - rmse(r.T_world_body) / std::max(1e-12, rmse(odom))),
              (odom.back().translation() - truth.back().translation()).norm(),
              (r.T_world_body.back().translation() - truth.back().translation()).norm(), solve_ms, r.iterations);
  return 0;
}

// The simulated odometry of `correct`: the true poses with a heading error growing by
// drift_per_m per metre travelled and the steps scaled by `scale`.
std::vector<Eigen::Isometry3d> drifted(const std::vector<Eigen::Isometry3d>& truth, double drift_per_m, double scale) {
  std::vector<Eigen::Isometry3d> odom;
  double heading_error = 0.0;
  for (std::size_t k = 0; k < truth.size(); ++k) {
    if (k == 0) {
      odom.push_back(truth[0]);
      continue;
    }
    const Eigen::Vector3d step = truth[k].translation() - truth[k - 1].translation();
    heading_error += drift_per_m * step.norm();
    const Eigen::AngleAxisd Rz(heading_error, Eigen::Vector3d::UnitZ());
    Eigen::Isometry3d T = truth[k];
    T.linear() = Rz * truth[k].linear();
    T.translation() = odom.back().translation() + Rz * (scale * step);
    odom.push_back(T);
  }
  return odom;
}

int bench_alias(const Args& a) {
  auto vocabulary = std::make_shared<const slam::loop::Vocabulary>(slam::loop::Vocabulary::load(a.vocab));
  const auto camera = slam::io::DatasetPlayer(a.dataset).calibration().camera;
  std::vector<slam::loop::LoopKeyFrame> keyframes;
  slam::loop::testing::for_each_dataset_keyframe(a.dataset, keyframe_options(a),
                                                 [&](const auto& k) { keyframes.push_back(with_depth(a, k.keyframe)); });
  std::vector<Eigen::Isometry3d> truth;
  for (const auto& kf : keyframes) truth.push_back(kf.T_world_camera);
  std::printf("alias %s: %zu keyframes (every %d frames from %d), odometry scale %g, plausibility %s\n",
              a.dataset.filename().string().c_str(), keyframes.size(), a.stride, a.offset, a.scale,
              a.plausibility ? "on" : "off");
  auto row = [&](const std::vector<Eigen::Isometry3d>& odom, const std::string& label, bool list_false) {
    slam::loop::LoopDetectorOptions dopt;
    if (!a.plausibility) dopt.max_correction_floor_m = dopt.max_rotation_correction_rad = 1e9;
    slam::loop::LoopDetector detector(vocabulary, camera, dopt);
    int accepted = 0, true_loops = 0, false_loops = 0, false_elsewhere = 0, implausible = 0, consistent = 0;
    double worst_error = 0.0, off_max = 0.0, off_at_true = 0.0;
    std::vector<double> true_ms;
    for (std::size_t k = 0; k < keyframes.size(); ++k) {
      slam::loop::LoopKeyFrame kf = keyframes[k];
      kf.T_world_camera = odom[k];
      const auto loop = detector.process(kf);
      const auto why = detector.last_rejection();
      implausible += why == slam::loop::LoopRejection::kImplausible;
      consistent += why != slam::loop::LoopRejection::kNoCandidate && why != slam::loop::LoopRejection::kNotConsistent;
      if (!loop) continue;
      ++accepted;
      const std::size_t j = static_cast<std::size_t>(loop->match_id);
      const Eigen::Isometry3d T_rel = truth[j].inverse() * truth[k];
      const Eigen::Isometry3d error = T_rel.inverse() * loop->T_match_query;
      const double e_t = error.translation().norm(), e_r = Eigen::AngleAxisd(error.linear()).angle();
      // How far the odometry's relative pose is off at this loop (what the loop corrects).
      const double off = ((odom[j].inverse() * odom[k]).inverse() * T_rel).translation().norm();
      const bool ok = e_t <= 0.3 && e_r <= 0.1;
      true_loops += ok;
      false_loops += !ok;
      const bool elsewhere = T_rel.translation().norm() > 1.8;
      false_elsewhere += !ok && elsewhere;
      worst_error = std::max(worst_error, ok ? e_t : worst_error);
      off_max = std::max(off_max, off);
      if (ok) off_at_true = std::max(off_at_true, off);
      if (!ok && list_false) {
        std::printf("    FALSE loop: keyframe %zu -> %zu, cameras %.2f m apart, measured %.2f m off the truth, %d inliers\n",
                    k, j, T_rel.translation().norm(), e_t, loop->inliers);
      }
    }
    std::printf("  %s: accepted %d (true %d, false %d of which %d with the cameras > 1.8 m apart); "
                "implausible %d of %d verified-or-tried keyframes; worst true-loop error %.3f m; odometry's relative "
                "pose off by up to %.2f m at the loops (%.2f m at true ones); odometry end error %.2f m\n",
                label.c_str(), accepted, true_loops, false_loops, false_elsewhere, implausible, consistent, worst_error,
                off_max, off_at_true, (odom.back().translation() - truth.back().translation()).norm());
  };
  char label[96];
  for (double drift : {0.0, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2}) {
    std::snprintf(label, sizeof label, "heading drift %5.3f rad/m", drift);
    // Without the check the same false loops come in every row: listed once.
    row(drifted(truth, drift, a.scale), label, a.plausibility || drift == 0.0);
  }
  // The tolerance window: the true poses, the second half of the run shifted by dx along +x
  // (odometry off by dx when it returns): the loops between the halves ask for a correction of
  // dx; a look-alike d away along x needs |dx - d| within the bound.
  for (double dx : {0.3, 0.45, 0.6, 0.9, 1.2, 2.4, 3.4, 3.6}) {
    std::vector<Eigen::Isometry3d> odom = truth;
    for (std::size_t k = truth.size() / 2; k < truth.size(); ++k) odom[k].translation().x() += dx;
    std::snprintf(label, sizeof label, "second half off by %4.2f m along x", dx);
    row(odom, label, a.plausibility);
  }
  // relocalize() has no tracked pose to check against: a map of the first half (true poses),
  // every keyframe of the second half relocalized in it; right when the camera it gives is within
  // 0.3 m and 0.1 rad of the truth.
  {
    slam::loop::LoopDetector detector(vocabulary, camera);
    const std::size_t half = keyframes.size() / 2;
    for (std::size_t k = 0; k < half; ++k) detector.process(keyframes[k]);
    // Without a prior, then with one 0.2 m off the truth (RelocalizationPrior's default bounds).
    for (bool with_prior : {false, true}) {
      int found = 0, right = 0;
      for (std::size_t k = half; k < keyframes.size(); ++k) {
        slam::loop::LoopDetector::RelocalizationPrior prior;
        prior.T_world_camera = Eigen::Translation3d(0.2, 0.0, 0.0) * truth[k];
        const auto r = with_prior ? detector.relocalize(keyframes[k], prior) : detector.relocalize(keyframes[k]);
        if (!r) continue;
        ++found;
        const Eigen::Isometry3d error =
            truth[k].inverse() * truth[static_cast<std::size_t>(r->match_id)] * r->T_match_query;
        right += error.translation().norm() <= 0.3 && Eigen::AngleAxisd(error.linear()).angle() <= 0.1;
      }
      std::printf("  relocalize() of the second half's %zu keyframes in a map of the first half%s: %d found, %d right, "
                  "%d wrong (more than 0.3 m / 0.1 rad off)\n",
                  keyframes.size() - half, with_prior ? ", with a prior 0.2 m off the truth (bounds 0.5 m, 0.3 rad)" : "",
                  found, right, found - right);
    }
  }
  return 0;
}

int bench_graph(const Args& a) {
  // A circle of radius 5 m driven once with a heading bias, closed by 10 loop edges.
  const int n = a.nodes;
  std::vector<Eigen::Isometry3d> truth, odom;
  double yaw_drift = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d(5, 0, 0);
  for (int k = 0; k < n; ++k) {
    const double th = 2.0 * M_PI * k / (n - 10);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = slam::loop::rotation_from_ypr(th + M_PI / 2, 0.01, 0.0);
    T.translation() = Eigen::Vector3d(5 * std::cos(th), 5 * std::sin(th), 0);
    truth.push_back(T);
    if (k > 0) {
      const Eigen::Vector3d step = truth[k].translation() - truth[k - 1].translation();
      yaw_drift += 0.002;
      p += Eigen::AngleAxisd(yaw_drift, Eigen::Vector3d::UnitZ()) * step;
    }
    Eigen::Isometry3d D = T;
    D.linear() = slam::loop::rotation_from_ypr(th + M_PI / 2 + yaw_drift, 0.01, 0.0);
    D.translation() = p;
    odom.push_back(D);
  }
  auto edges = slam::loop::sequential_edges(odom, 4);
  for (int k = 0; k < 10; ++k) {
    const auto i = static_cast<std::size_t>(n - 10 + k), j = static_cast<std::size_t>(k);
    edges.push_back({j, i, truth[j].inverse() * truth[i], slam::loop::EdgeKind::kLoop});
  }
  slam::loop::PoseGraphOptions o;
  if (a.huber > 0) o.loop_huber_sigmas = a.huber;
  std::vector<double> ms;
  slam::loop::PoseGraphResult r;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = Clock::now();
    r = slam::loop::optimize_pose_graph(odom, edges, {}, o);
    ms.push_back(ms_since(t0));
  }
  double before = 0, after = 0;
  for (int k = 0; k < n; ++k) {
    before = std::max(before, (odom[k].translation() - truth[k].translation()).norm());
    after = std::max(after, (r.T_world_body[k].translation() - truth[k].translation()).norm());
  }
  std::printf("pose graph: %d nodes, %zu edges (4 neighbours + 10 loops): solve median %.1f ms, max %.1f ms "
              "(5 runs), %d iterations; max position error %.2f -> %.3f m (loop Huber %.0f sigmas)\n",
              n, edges.size(), percentile(ms, 0.5), percentile(ms, 1.0), r.iterations, before, after, o.loop_huber_sigmas);
  return 0;
}

}  // namespace

int bench_geometry(const Args& a) {
  using slam::loop::DepthCloud;
  using slam::loop::GeometricRejection;
  const api::CameraIntrinsics camera = slam::io::DatasetPlayer(a.dataset).calibration().camera;
  const slam::loop::GeometricLoopOptions geo;
  const double keep = geo.min_structure_fraction * geo.min_eigenvalue;
  std::vector<Eigen::Isometry3d> truth;
  std::vector<api::Time> stamps;
  std::vector<std::shared_ptr<const DepthCloud>> clouds;
  std::vector<double> cloud_ms, structure;
  slam::loop::testing::for_each_dataset_keyframe(a.dataset, keyframe_options(a), [&](const slam::loop::testing::DatasetKeyFrame& k) {
    truth.push_back(k.keyframe.T_world_camera);
    stamps.push_back(k.keyframe.t);
    const auto t0 = Clock::now();
    auto c = std::make_shared<const DepthCloud>(slam::loop::make_depth_cloud(k.depth, camera, geo.cloud));
    cloud_ms.push_back(ms_since(t0));
    structure.push_back(c->structure_eigenvalue);
    clouds.push_back(std::move(c));
  });
  const std::size_t n = truth.size();
  std::size_t kept = 0;
  for (double e : structure) kept += e >= keep ? 1 : 0;
  std::printf("%s: %zu keyframes (every %d-th frame from %d); depth cloud %.1f ms median, %.1f max; "
              "structure eigenvalue p10 %.4f median %.4f p90 %.4f max %.4f; with structure (>= %.3f): %zu\n",
              a.dataset.string().c_str(), n, a.stride, a.offset, percentile(cloud_ms, 0.5), percentile(cloud_ms, 1.0),
              percentile(structure, 0.1), percentile(structure, 0.5), percentile(structure, 0.9),
              percentile(structure, 1.0), keep, kept);
  // True revisits: a keyframe whose camera is within 0.5 m and 0.5 rad of one > 10 s older.
  std::size_t revisits = 0, revisits_structured = 0;
  for (std::size_t q = 0; q < n; ++q) {
    bool any = false, structured = false;
    for (std::size_t m = 0; m < q; ++m) {
      if (api::seconds_between(stamps[q], stamps[m]) < 10.0) continue;
      const Eigen::Isometry3d d = truth[m].inverse() * truth[q];
      if (d.translation().norm() > 0.5 || Eigen::AngleAxisd(d.linear()).angle() > 0.5) continue;
      any = true;
      structured = structured || (structure[q] >= keep && structure[m] >= keep);
    }
    revisits += any ? 1 : 0;
    revisits_structured += structured ? 1 : 0;
  }
  std::printf("true revisits (> 10 s, within 0.5 m / 0.5 rad): %zu keyframes, %zu of them with structure at both ends\n",
              revisits, revisits_structured);
  for (const double drift : {0.0, a.drift_per_m}) {
    const double scale = drift == 0.0 ? 1.0 : a.scale;
    const std::vector<Eigen::Isometry3d> odom = drifted(truth, drift, scale);
    slam::loop::LoopDetectorOptions rules;
    rules.max_correction_cap_m = 0.5;  // as the loop closer
    slam::loop::GeometricLoopDetector detector(rules, geo);
    std::size_t loops = 0, wrong = 0, icp_runs = 0;
    std::size_t why[7] = {0, 0, 0, 0, 0, 0, 0};  // by GeometricRejection (no floor patches here)
    std::vector<double> ms;
    double worst_m = 0.0, worst_rad = 0.0, best_eigen = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      const auto t0 = Clock::now();
      const auto loop = detector.process(static_cast<slam::map::Id>(k), stamps[k], odom[k], clouds[k]);
      ms.push_back(ms_since(t0) + cloud_ms[k]);
      const auto& r = detector.last_report();
      icp_runs += r.candidates;
      best_eigen = std::max(best_eigen, r.best_eigenvalue);
      ++why[static_cast<int>(r.rejection)];
      if (!loop) continue;
      ++loops;
      const Eigen::Isometry3d err =
          (truth[static_cast<std::size_t>(loop->match_id)].inverse() * truth[k]).inverse() * loop->T_match_query;
      const double e_m = err.translation().norm(), e_rad = Eigen::AngleAxisd(err.linear()).angle();
      worst_m = std::max(worst_m, e_m);
      worst_rad = std::max(worst_rad, e_rad);
      wrong += (e_m > 0.3 || e_rad > 0.1) ? 1 : 0;
    }
    std::printf("odometry drift %.3f rad/m, scale %.3f: %zu loops (%zu false; worst %.3f m, %.4f rad); ICP runs %zu, "
                "best eigenvalue %.4f; keyframes by rejection: none-stored %zu, no candidate %zu, icp %zu, degenerate %zu, "
                "implausible %zu; time per keyframe %.1f ms median, %.1f max; clouds kept %zu (%.1f MB)\n",
                drift, scale, loops, wrong, worst_m, worst_rad, icp_runs, best_eigen,
                why[static_cast<int>(GeometricRejection::kNoCloud)], why[static_cast<int>(GeometricRejection::kNoCandidate)],
                why[static_cast<int>(GeometricRejection::kIcp)], why[static_cast<int>(GeometricRejection::kDegenerate)],
                why[static_cast<int>(GeometricRejection::kImplausible)], percentile(ms, 0.5), percentile(ms, 1.0),
                detector.stored(), static_cast<double>(detector.stored_bytes()) / 1e6);
  }
  return 0;
}

int bench_floor(const Args& a) {
  using slam::loop::FloorPatch;
  const api::Calibration calibration = slam::io::DatasetPlayer(a.dataset).calibration();
  const Eigen::Isometry3d T_camera_body = calibration.T_body_camera.inverse();
  std::vector<Eigen::Isometry3d> body;  // true body poses
  std::vector<api::Time> stamps;
  std::vector<FloorPatch> patches;
  std::vector<double> patch_ms, contrast, repeat;
  slam::loop::testing::for_each_dataset_keyframe(a.dataset, keyframe_options(a), [&](const slam::loop::testing::DatasetKeyFrame& k) {
    body.push_back(k.keyframe.T_world_camera * T_camera_body);
    stamps.push_back(k.keyframe.t);
    const std::clock_t c0 = std::clock();
    patches.push_back(slam::loop::make_floor_patch(k.color, k.depth, calibration.camera, calibration.T_body_camera));
    patch_ms.push_back(1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
    if (!patches.back().empty()) {
      contrast.push_back(patches.back().contrast);
      repeat.push_back(patches.back().self_similarity);
    }
  });
  const std::size_t n = body.size();
  const double max_repeat = slam::loop::FloorAlignOptions{}.max_self_similarity;
  const auto repeating = std::count_if(repeat.begin(), repeat.end(), [&](double r) { return r > max_repeat; });
  std::printf("%s: %zu keyframes (every %d-th frame from %d); floor patch %.1f ms CPU median, %.1f max; with a patch: %zu "
              "(contrast median %.2f grey levels; self-similarity min %.2f p10 %.2f median %.2f p90 %.2f max %.2f, above %.2f: %td)\n",
              a.dataset.string().c_str(), n, a.stride, a.offset, percentile(patch_ms, 0.5), percentile(patch_ms, 1.0),
              contrast.size(), percentile(contrast, 0.5), percentile(repeat, 0.0), percentile(repeat, 0.1),
              percentile(repeat, 0.5), percentile(repeat, 0.9), percentile(repeat, 1.0), max_repeat, repeating);
  const auto yaw_of = [](const Eigen::Isometry3d& T) { return slam::loop::yaw_pitch_roll(T.linear()).x(); };
  struct Pair {
    std::size_t q, m;
  };
  const double bounds[4] = {0.0, 0.3, 0.8, 3.0};
  const char* names[3] = {"same place (< 0.3 m)", "overlapping (0.3-0.8 m)", "another place (0.8-3 m)"};
  std::vector<Pair> classes[3];
  for (std::size_t q = 0; q < n; ++q) {
    for (std::size_t m = 0; m < q; ++m) {
      if (patches[q].empty() || patches[m].empty() || api::seconds_between(stamps[q], stamps[m]) < 10.0) continue;
      const Eigen::Isometry3d d = body[m].inverse() * body[q];
      if (std::abs(yaw_of(d)) > 0.5) continue;
      const double dist = d.translation().head<2>().norm();
      for (int c = 0; c < 3; ++c) {
        if (dist >= bounds[c] && dist < bounds[c + 1]) classes[c].push_back({q, m});
      }
    }
  }
  slam::loop::FloorAlignOptions align_options;
  if (a.min_overlap >= 0) align_options.min_overlap_fraction = a.min_overlap;
  std::vector<double> align_ms;
  for (int c = 0; c < 3; ++c) {
    // At most max_pairs, spread evenly over the class.
    const std::size_t total = classes[c].size();
    const std::size_t take = std::min<std::size_t>(total, static_cast<std::size_t>(a.max_pairs));
    std::size_t accepted = 0, right = 0, wrong = 0;
    double worst_m = 0.0, worst_rad = 0.0, best_wrong_ncc = 0.0;
    // How far off the truth the wrong ones are (a floor that repeats itself: the repeat).
    double wrong_min_m = 1e9, wrong_max_m = 0.0;
    for (std::size_t i = 0; i < take; ++i) {
      const Pair p = classes[c][i * total / take];
      const Eigen::Isometry3d truth = body[p.m].inverse() * body[p.q];
      const std::clock_t c0 = std::clock();
      const slam::loop::FloorAlignment al =
          slam::loop::align_floor_patches(patches[p.q], patches[p.m], yaw_of(truth) + 0.035, align_options);
      align_ms.push_back(1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
      if (!al.accepted) continue;
      ++accepted;
      const Eigen::Isometry3d err = truth.inverse() * al.T_match_query;
      const double e_m = err.translation().head<2>().norm(), e_rad = std::abs(yaw_of(err));
      if (e_m <= 0.02 && e_rad <= 0.02) {
        ++right;
        worst_m = std::max(worst_m, e_m);
        worst_rad = std::max(worst_rad, e_rad);
      } else {
        ++wrong;
        best_wrong_ncc = std::max(best_wrong_ncc, al.correlation);
        wrong_min_m = std::min(wrong_min_m, e_m);
        wrong_max_m = std::max(wrong_max_m, e_m);
      }
    }
    std::printf("%s: %zu pairs, %zu aligned: %zu accepted, %zu right (worst %.1f mm, %.4f rad), %zu wrong (best ncc %.2f, "
                "%.2f-%.2f m off the truth)\n",
                names[c], total, take, accepted, right, 1e3 * worst_m, worst_rad, wrong, best_wrong_ncc,
                wrong ? wrong_min_m : 0.0, wrong_max_m);
  }
  std::printf("alignment %.1f ms CPU median, %.1f max (%zu)\n", percentile(align_ms, 0.5), percentile(align_ms, 1.0),
              align_ms.size());
  return 0;
}

int main(int argc, char** argv) {
  try {
    const Args a = parse(argc, argv);
    if (a.mode == "vocab") return bench_vocab(a);
    if (a.mode == "place") return bench_place(a);
    if (a.mode == "detect") return bench_detect(a);
    if (a.mode == "correct") return bench_correct(a);
    if (a.mode == "graph") return bench_graph(a);
    if (a.mode == "alias") return bench_alias(a);
    if (a.mode == "geometry") return bench_geometry(a);
    if (a.mode == "floor") return bench_floor(a);
    throw std::invalid_argument("unknown mode " + a.mode + " (vocab, place, detect, correct, alias, graph, geometry, floor)");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "loop_bench: %s\n", e.what());
    return 1;
  }
}
