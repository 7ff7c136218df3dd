// Loop closure for a pipeline (loop_closer.hpp, docs/loop.md "Loop closer").
//
// State: one node per keyframe, with the pipeline's own pose (P_odom, body, levelled frame) and
// the corrected one (P_corr); the correction of a node is C = P_corr * P_odom^-1. The live
// correction is the newest node's (or a relocalization's). Nodes and edges change on the loop
// thread only (or the synchronous caller), while it holds work_mutex (one keyframe's processing,
// start to end) and, for each change, mutex; so a reader holding either sees them stable, and one
// holding work_mutex sees them between two keyframes: consistent (every node has its words, every
// loop edge its optimization). The detector is used under detector_mutex (the loop thread, and
// relocalize() from the tracking thread when it is free). Lock order: work_mutex, detector_mutex,
// mutex.

#include "slam/loop/loop_closer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <thread>
#include <vector>

#include "map_file.hpp"
#include "slam/features/depth.hpp"
#include "slam/features/gray_image.hpp"
#include "slam/features/orb.hpp"
#include "slam/geometry/camera.hpp"

namespace slam::loop {

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Loaded keyframes enter the database with stamps moved this far before this run's, so that the
// database's "near in time" rule never hides them.
constexpr std::int64_t kLoadedStampOffsetNs = 1'000'000'000'000'000;  // ~11.6 days
// This run's keyframes enter the database with ids this far above the loaded ones, so that its
// "near in id" rule never hides the end of a loaded map.
constexpr map::Id kRunIdGap = 1000;

// Union-find over node indices: the components of the pose graph.
struct Components {
  explicit Components(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), std::size_t{0}); }
  std::size_t find(std::size_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void join(std::size_t a, std::size_t b) { parent[find(a)] = find(b); }
  std::vector<std::size_t> parent;
};

}  // namespace

struct LoopCloser::Impl {
  struct Node {
    api::Time t;
    bool loaded = false;
    api::Time file_t;  // loaded: the stamp in the file (t is moved back, see kLoadedStampOffsetNs)
    map::Id source_id = map::kNoId;
    Eigen::Isometry3d P_odom = Eigen::Isometry3d::Identity();  // levelled frame, body
    Eigen::Isometry3d P_corr = Eigen::Isometry3d::Identity();
    std::shared_ptr<const map::FrameFeatures> features;
    BowVector bow;
    Eigen::Isometry3d correction() const { return P_corr * P_odom.inverse(); }
  };
  struct PendingRelocalization {
    std::size_t match = 0;
    Eigen::Isometry3d T_match_frame = Eigen::Isometry3d::Identity();  // bodies
    Eigen::Isometry3d P_odom_frame = Eigen::Isometry3d::Identity();
  };
  struct Queued {
    LoopKeyFrameInput keyframe;
    bool relocalize_only = false;
  };

  Impl(std::shared_ptr<const Vocabulary> vocabulary, const api::Calibration& calibration, const LoopCloserOptions& o)
      : vocabulary(std::move(vocabulary)),
        calibration(calibration),
        options(o),
        camera([&] {
          api::CameraIntrinsics k = calibration.camera;
          k.distortion.clear();
          return k;
        }()),
        distorted(calibration.camera),
        detector(this->vocabulary, camera, o.detector),
        orb([&] {
          features::OrbOptions oo;
          oo.num_features = o.orb_features;
          return oo;
        }()),
        geometric(o.detector, o.geometric, calibration.T_body_camera) {
    if (options.sequential_neighbours < 1 || options.queue_capacity < 1 || options.map_anchor_consistency < 1) {
      throw std::invalid_argument("loop closer: options out of range");
    }
    T_body_camera = calibration.T_body_camera;
    T_camera_body = T_body_camera.inverse();
    T_level_world = options.T_level_world;
    T_world_level = T_level_world.inverse();
    if (!options.synchronous) worker = std::thread([this] { run(); });
  }

  // Node index <-> detector id.
  map::Id detector_id(std::size_t n) const {
    const auto id = static_cast<map::Id>(n);
    return n < loaded_nodes ? id : id + kRunIdGap;
  }
  std::size_t node_of(map::Id id) const {
    const auto n = static_cast<std::size_t>(id);
    return n < loaded_nodes ? n : n - static_cast<std::size_t>(kRunIdGap);
  }

  // Frames: pipeline world camera <-> levelled body.
  Eigen::Isometry3d level_body(const Eigen::Isometry3d& T_world_camera) const {
    return T_level_world * T_world_camera * T_camera_body;
  }
  Eigen::Isometry3d level_camera(const Eigen::Isometry3d& P_body) const { return P_body * T_body_camera; }
  Eigen::Isometry3d to_world(const Eigen::Isometry3d& C_level) const { return T_world_level * C_level * T_level_world; }

  std::shared_ptr<const map::FrameFeatures> extract(const api::ImageFrame& image) {
    auto f = std::make_shared<map::FrameFeatures>();
    if (image.color.empty() || !image.color.data) return f;
    features::to_gray(image.color, &gray);
    if (gray.width <= 0) return f;
    orb.extract(gray, &orb_out);
    const auto& K = calibration.camera;
    const api::Image& depth = image.depth;
    const bool has_depth = !depth.empty() && depth.data && depth.width == K.width && depth.height == K.height &&
                           (depth.format == api::PixelFormat::kDepthU16 || depth.format == api::PixelFormat::kDepthF32) &&
                           depth.data->size() >= depth.step * static_cast<std::size_t>(depth.height);
    const auto& pyr = orb.pyramid();
    f->points.reserve(orb_out.keypoints.size());
    for (const auto& kp : orb_out.keypoints) {
      map::KeyPointObs o;
      o.octave = kp.octave;
      o.scale = pyr.scale_factors[static_cast<std::size_t>(std::clamp(kp.octave, 0, pyr.num_levels - 1))];
      const int u = static_cast<int>(std::lround(kp.uv.x())), v = static_cast<int>(std::lround(kp.uv.y()));
      if (has_depth) o.depth_m = features::depth_at(depth, u, v, 1e-6, 1e9);  // the detector takes its range
      Eigen::Vector2d uv = kp.uv.cast<double>();
      if (distorted.has_distortion()) {
        const Eigen::Vector2d xn = distorted.undistort(Eigen::Vector2d((uv.x() - K.cx) / K.fx, (uv.y() - K.cy) / K.fy));
        uv = Eigen::Vector2d(K.fx * xn.x() + K.cx, K.fy * xn.y() + K.cy);
      }
      o.uv_px = uv;
      f->points.push_back(o);
    }
    f->point_descriptors = orb_out.descriptors;
    return f;
  }

  // --- the loop thread ------------------------------------------------------------------------

  void run() {
    for (;;) {
      Queued q;
      {
        std::unique_lock<std::mutex> lock(mutex);
        // A map save waiting for the state between two keyframes goes first (it only copies).
        work.wait(lock, [&] { return (stop || !queue.empty()) && snapshots_waiting == 0; });
        if (queue.empty()) return;
        q = std::move(queue.front());
        queue.pop_front();
        busy = true;
      }
      {
        std::lock_guard<std::mutex> work_lock(work_mutex);
        if (q.relocalize_only) {
          relocalize_frame(std::move(q.keyframe));
        } else {
          process(std::move(q.keyframe));
        }
      }
      {
        std::lock_guard<std::mutex> lock(mutex);
        busy = false;
      }
      idle.notify_all();
    }
  }

  void process(LoopKeyFrameInput in) {
    const auto t0 = std::chrono::steady_clock::now();
    if (!in.features) in.features = extract(in.image);
    // The depth cloud of the geometric cue (timed with it, below).
    std::shared_ptr<const DepthCloud> cloud;
    double cloud_ms = 0.0;
    if (options.geometric_loops && !in.image.depth.empty()) {
      const auto tc = std::chrono::steady_clock::now();
      cloud = std::make_shared<const DepthCloud>(make_depth_cloud(in.image.depth, calibration.camera, options.geometric.cloud));
      cloud_ms = ms_since(tc);
    }
    // The floor patch of the floor-texture cue (timed with the geometric cue).
    std::shared_ptr<const FloorPatch> floor;
    if (options.geometric_loops && options.floor_loops && !in.image.color.empty()) {
      const auto tc = std::chrono::steady_clock::now();
      auto patch = std::make_shared<FloorPatch>(make_floor_patch(in.image.color, in.image.depth, calibration.camera,
                                                                 calibration.T_body_camera, options.geometric.floor_patch));
      if (!patch->empty()) floor = std::move(patch);
      cloud_ms += ms_since(tc);
    }
    in.image = {};
    const Eigen::Isometry3d P_odom = level_body(in.T_world_camera);
    std::size_t n = 0;
    Eigen::Isometry3d P_corr;
    {
      std::lock_guard<std::mutex> lock(mutex);
      n = nodes.size();
      // A new node carries the live correction (a relocalization's, if one came since).
      P_corr = C_live * P_odom;
      Node node;
      node.t = in.t;
      node.source_id = in.source_id;
      node.P_odom = P_odom;
      node.P_corr = P_corr;
      node.features = in.features;
      nodes.push_back(std::move(node));
      if (in.after_loss) segment_start = n;
      for (std::size_t i = std::max(segment_start, n >= static_cast<std::size_t>(options.sequential_neighbours)
                                                       ? n - static_cast<std::size_t>(options.sequential_neighbours)
                                                       : std::size_t{0});
           i < n; ++i) {
        edges.push_back({i, n, nodes[i].P_odom.inverse() * P_odom, EdgeKind::kSequential});
      }
      if (pending) {
        // The relocalized frame's place, carried to this keyframe by the odometry since.
        edges.push_back({pending->match, n, pending->T_match_frame * pending->P_odom_frame.inverse() * P_odom,
                         EdgeKind::kLoop});
        pending.reset();
      }
      ++stats.keyframes;
    }

    LoopKeyFrame lk;
    lk.id = detector_id(n);
    lk.t = in.t;
    lk.T_world_camera = level_camera(P_corr);
    lk.features = in.features;
    std::optional<LoopCandidate> loop;
    std::optional<LoopCandidate> anchor;
    BowVector bow;
    LoopRejection rejection = LoopRejection::kNone;
    {
      std::lock_guard<std::mutex> lock(detector_mutex);
      loop = detector.process(lk);
      rejection = detector.last_rejection();
      if (const BowVector* b = detector.database().bow(lk.id)) bow = *b;
      if (loaded_nodes > 0 && !localized && !loop) {
        LoopKeyFrame probe = lk;
        anchor = detector.relocalize(probe, 0, static_cast<map::Id>(loaded_nodes) - 1);
      }
    }
    // The geometric cue: only where ORB gave no loop (it keeps every keyframe either way).
    std::optional<LoopCandidate> geo;
    if (options.geometric_loops) {
      const auto tg = std::chrono::steady_clock::now();
      if (loop) {
        geometric.insert(lk.id, lk.t, lk.T_world_camera, cloud, floor, true);
      } else {
        geo = geometric.process(lk.id, lk.t, lk.T_world_camera, cloud, floor);
      }
      const double ms = cloud_ms + ms_since(tg);
      const GeometricLoopReport report = geometric.last_report();
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.geometric_processed;
      stats.geometric_total_ms += ms;
      stats.geometric_max_ms = std::max(stats.geometric_max_ms, ms);
      stats.geometric_cloud_bytes = geometric.stored_bytes();
      stats.geometric_keyframes = geometric.stored();
      stats.floor_keyframes = geometric.stored_floor_patches();
      if (!loop) {
        stats.geometric_icp_runs += report.candidates;
        stats.floor_alignments += report.floor_alignments;
        switch (report.rejection) {
          case GeometricRejection::kNone: break;
          case GeometricRejection::kNoCloud: ++stats.geometric_no_cloud; break;
          case GeometricRejection::kNoCandidate: ++stats.geometric_no_candidate; break;
          case GeometricRejection::kIcp: ++stats.geometric_icp_failed; break;
          case GeometricRejection::kDegenerate: ++stats.geometric_degenerate; break;
          case GeometricRejection::kFloorMismatch: ++stats.floor_mismatch; break;
          case GeometricRejection::kImplausible: ++stats.geometric_implausible; break;
        }
      }
    }
    if (!loop && geo) {
      // A depth-geometry loop into a loaded map cannot happen (loaded keyframes have no cloud).
      loop = geo;
      anchor.reset();
    }
    {
      std::lock_guard<std::mutex> lock(mutex);
      nodes[n].bow = std::move(bow);
      switch (rejection) {
        case LoopRejection::kNone: break;
        case LoopRejection::kNoCandidate: ++stats.no_candidate; break;
        case LoopRejection::kNotConsistent: ++stats.not_consistent; break;
        case LoopRejection::kTooFewMatches: ++stats.too_few_matches; break;
        case LoopRejection::kGeometry: ++stats.geometry; break;
        case LoopRejection::kImplausible: ++stats.implausible; break;
      }
    }
    if (loop) {
      // A loop into a loaded map, before any anchor: the run started where the map did (the
      // frames agreed, or the drift check would have refused it), and this is its anchor.
      const bool anchors = loaded_nodes > 0 && !localized && node_of(loop->match_id) < loaded_nodes;
      if (anchors) {
        std::lock_guard<std::mutex> lock(mutex);
        localized = true;
        stats.localized_in_map = true;
      }
      close_loop(n, *loop, anchors ? LoopCorrection::Kind::kMapLocalized : LoopCorrection::Kind::kLoop);
    } else if (anchor) {
      try_anchor(n, *anchor);
    } else if (loaded_nodes > 0 && !localized) {
      anchor_run = 0;
    }
    std::lock_guard<std::mutex> lock(mutex);
    stats.max_keyframe_ms = std::max(stats.max_keyframe_ms, ms_since(t0));
  }

  void relocalize_frame(LoopKeyFrameInput in);
  // match_before: only the nodes stamped before it (none: every node of the run).
  std::optional<LoopRelocalization> relocalize(api::Time t, std::shared_ptr<const map::FrameFeatures> features,
                                               const Eigen::Isometry3d* T_world_camera_prior,
                                               const RelocalizationBounds& bounds,
                                               std::optional<api::Time> match_before = std::nullopt) const;

  Eigen::Isometry3d body_edge(const LoopCandidate& c) const { return T_body_camera * c.T_match_query * T_camera_body; }

  // A verified loop from node n to c.match_id: add the edge, optimize, publish.
  void close_loop(std::size_t n, const LoopCandidate& c, LoopCorrection::Kind kind) {
    const std::size_t m = node_of(c.match_id);
    {
      std::lock_guard<std::mutex> lock(mutex);
      edges.push_back({m, n, body_edge(c), EdgeKind::kLoop});
      if (kind == LoopCorrection::Kind::kLoop) ++stats.loops_accepted;
      if (c.geometry == LoopGeometry::kDepthIcp) ++stats.geometric_loops;
      if (c.geometry == LoopGeometry::kFloorTexture) ++stats.floor_loops;
    }
    optimize();
    publish(kind, nodes_t(n), nodes_t(m), c.inliers, c.T_match_query, cue_of(c.geometry));
  }

  // A node's stamp as the outside knows it (a loaded node's: its own run's clock).
  api::Time nodes_t(std::size_t i) {
    std::lock_guard<std::mutex> lock(mutex);
    return nodes[i].loaded ? nodes[i].file_t : nodes[i].t;
  }

  // Map anchoring: node n relocalized in the loaded map; accepted once consecutive keyframes
  // agree on the correction.
  void try_anchor(std::size_t n, const LoopCandidate& c) {
    Eigen::Isometry3d C;
    {
      std::lock_guard<std::mutex> lock(mutex);
      const std::size_t m = node_of(c.match_id);
      C = nodes[m].P_corr * body_edge(c) * nodes[n].P_odom.inverse();
    }
    const bool agrees = anchor_run > 0 &&
                        (C.translation() - anchor_C.translation()).norm() <= options.map_anchor_tolerance_m &&
                        Eigen::AngleAxisd(C.linear() * anchor_C.linear().transpose()).angle() <=
                            options.map_anchor_tolerance_rad;
    anchor_run = agrees ? anchor_run + 1 : 1;
    anchor_C = C;
    if (anchor_run < options.map_anchor_consistency) return;
    {
      // This run's nodes move rigidly into the map first, so that the graph starts near its
      // solution.
      std::lock_guard<std::mutex> lock(mutex);
      for (std::size_t i = loaded_nodes; i < nodes.size(); ++i) nodes[i].P_corr = C * nodes[i].P_odom;
      C_live = C;
      localized = true;
      stats.localized_in_map = true;
    }
    close_loop(n, c, LoopCorrection::Kind::kMapLocalized);
  }

  void optimize() {
    std::vector<Eigen::Isometry3d> poses;
    std::vector<PoseGraphEdge> graph_edges;
    std::vector<std::size_t> fixed;
    {
      std::lock_guard<std::mutex> lock(mutex);
      poses.reserve(nodes.size());
      for (const Node& node : nodes) poses.push_back(node.P_corr);
      graph_edges = edges;
      Components comp(nodes.size());
      for (const auto& e : edges) comp.join(e.from, e.to);
      std::vector<bool> anchored(nodes.size(), false);
      // The loaded map is the reference; without one, the first keyframe is.
      for (std::size_t i = 0; i < loaded_nodes; ++i) {
        fixed.push_back(i);
        anchored[comp.find(i)] = true;
      }
      // Every other component keeps its first node where it is.
      for (std::size_t i = 0; i < nodes.size(); ++i) {
        const std::size_t r = comp.find(i);
        if (!anchored[r]) {
          fixed.push_back(i);
          anchored[r] = true;
        }
      }
    }
    const auto t0 = std::chrono::steady_clock::now();
    const PoseGraphResult result = optimize_pose_graph(poses, graph_edges, fixed, options.graph);
    const double ms = ms_since(t0);
    std::vector<std::pair<map::Id, Eigen::Isometry3d>> moved;
    {
      std::lock_guard<std::mutex> lock(mutex);
      for (std::size_t i = 0; i < result.T_world_body.size(); ++i) {
        if (!result.T_world_body[i].matrix().allFinite()) continue;
        nodes[i].P_corr = result.T_world_body[i];
        moved.emplace_back(detector_id(i), level_camera(nodes[i].P_corr));
      }
      if (pending) {
        C_live = nodes[pending->match].P_corr * pending->T_match_frame * pending->P_odom_frame.inverse();
      } else {
        C_live = nodes.back().correction();
      }
      ++stats.graph_optimizations;
      stats.last_graph_ms = ms;
      stats.max_graph_ms = std::max(stats.max_graph_ms, ms);
    }
    // The geometric detector is the loop thread's alone (optimize() runs there).
    for (const auto& [id, T] : moved) geometric.set_pose(id, T);
    std::lock_guard<std::mutex> lock(detector_mutex);
    for (const auto& [id, T] : moved) detector.set_pose(id, T);
  }

  // Under no lock: builds the event from the current state.
  static LoopCorrection::Cue cue_of(LoopGeometry g) {
    switch (g) {
      case LoopGeometry::kDepthIcp: return LoopCorrection::Cue::kDepth;
      case LoopGeometry::kFloorTexture: return LoopCorrection::Cue::kFloor;
      default: return LoopCorrection::Cue::kOrb;
    }
  }

  void publish(LoopCorrection::Kind kind, api::Time t, api::Time match_t, int inliers,
               const Eigen::Isometry3d& T_match_camera, LoopCorrection::Cue cue = LoopCorrection::Cue::kOrb) {
    auto event = std::make_shared<LoopCorrection>();
    event->kind = kind;
    event->cue = cue;
    event->T_match_camera = T_match_camera;
    event->t = t;
    event->match_t = match_t;
    event->inliers = inliers;
    std::lock_guard<std::mutex> lock(mutex);
    event->T_world_odom = to_world(C_live);
    event->keyframes.reserve(nodes.size() - loaded_nodes);
    for (std::size_t i = loaded_nodes; i < nodes.size(); ++i) {
      event->keyframes.emplace_back(nodes[i].t, to_world(nodes[i].correction()));
    }
    latest_event = std::move(event);
  }

  void drain() {
    std::unique_lock<std::mutex> lock(mutex);
    idle.wait(lock, [&] { return queue.empty() && !busy; });
  }

  std::shared_ptr<const Vocabulary> vocabulary;
  api::Calibration calibration;
  LoopCloserOptions options;
  api::CameraIntrinsics camera;  // the undistorted keypoints' pinhole
  geometry::PinholeCamera distorted;
  Eigen::Isometry3d T_body_camera, T_camera_body, T_level_world, T_world_level;

  // Held by whoever processes a keyframe (the loop thread, or add_keyframe() when synchronous)
  // and by a map save's snapshot (see the file comment).
  mutable std::mutex work_mutex;
  // One map save at a time (they may share a path and its temporary file).
  mutable std::mutex save_mutex;

  // Loop thread only (or under detector_mutex).
  mutable std::mutex detector_mutex;
  LoopDetector detector;
  features::OrbExtractor orb;
  features::GrayImage gray;
  features::OrbFeatures orb_out;
  // The loop thread only (processing holds work_mutex): not used by relocalize().
  GeometricLoopDetector geometric;
  int anchor_run = 0;
  Eigen::Isometry3d anchor_C = Eigen::Isometry3d::Identity();

  // Under mutex.
  mutable std::mutex mutex;
  std::condition_variable work, idle;
  std::deque<Queued> queue;
  bool busy = false, stop = false, finished = false;
  int snapshots_waiting = 0;  // map saves waiting for work_mutex: the loop thread lets them go first
  std::vector<Node> nodes;
  std::vector<PoseGraphEdge> edges;
  std::size_t segment_start = 0;
  std::size_t loaded_nodes = 0;
  bool localized = false;
  Eigen::Isometry3d C_live = Eigen::Isometry3d::Identity();  // levelled frame
  std::optional<PendingRelocalization> pending;
  std::shared_ptr<const LoopCorrection> latest_event;
  std::optional<api::Time> last_t;
  LoopCloserStats stats;
  LoopCloser* owner = nullptr;
  std::thread worker;
};

void LoopCloser::Impl::relocalize_frame(LoopKeyFrameInput in) {
  if (!in.features) in.features = extract(in.image);
  const api::Time t = in.t;
  const Eigen::Isometry3d T_world_camera = in.T_world_camera;
  // The loop thread itself: relocalize() never finds the detector busy here.
  // The pipeline's own pose is its prediction through the loss: the prior.
  auto found = relocalize(t, std::move(in.features), in.no_prior ? nullptr : &T_world_camera, in.prior_bounds,
                          in.match_before);
  if (found) {
    owner->accept_relocalization(*found, t, T_world_camera);
  }
}

RelocalizationBounds relocalization_bounds(double travelled_m, double turned_rad) {
  // An odometry that is not finite says nothing: bounds that accept nothing.
  if (!std::isfinite(travelled_m) || !std::isfinite(turned_rad)) return RelocalizationBounds{0.0, 0.0, 0.0, 0.0};
  const RelocalizationBounds cap;
  RelocalizationBounds b;
  b.max_distance_m = std::min(cap.max_distance_m, 0.2 + 0.05 * std::abs(travelled_m));
  b.max_rotation_rad = std::min(cap.max_rotation_rad, 0.05 + 0.05 * std::abs(turned_rad) + 0.01 * std::abs(travelled_m));
  b.search_distance_m = std::min(b.max_distance_m, 0.05 + 0.02 * std::abs(travelled_m));
  b.search_rotation_rad = std::min(b.max_rotation_rad, 0.02 + 0.02 * std::abs(turned_rad) + 0.005 * std::abs(travelled_m));
  return b;
}

LoopCloser::LoopCloser(std::shared_ptr<const Vocabulary> vocabulary, const api::Calibration& calibration,
                       const LoopCloserOptions& options)
    : impl_(std::make_unique<Impl>(std::move(vocabulary), calibration, options)) {
  impl_->owner = this;
}

LoopCloser::~LoopCloser() { finish(); }

void LoopCloser::add_keyframe(LoopKeyFrameInput keyframe) {
  Impl& s = *impl_;
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (s.finished || (s.last_t && keyframe.t <= *s.last_t)) return;
    s.last_t = keyframe.t;
    if (!s.options.synchronous) {
      if (s.queue.size() >= s.options.queue_capacity) {
        // Never hold tracking up: the oldest waiting keyframe goes (its successor will carry
        // the sequence on, without an edge to it).
        s.queue.pop_front();
        ++s.stats.keyframes_dropped;
      }
      s.queue.push_back({std::move(keyframe)});
    }
  }
  if (s.options.synchronous) {
    std::lock_guard<std::mutex> work_lock(s.work_mutex);
    s.process(std::move(keyframe));
  } else {
    s.work.notify_one();
  }
}

Eigen::Isometry3d LoopCloser::correction() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->to_world(impl_->C_live);
}

std::shared_ptr<const LoopCorrection> LoopCloser::take_correction() {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return std::exchange(impl_->latest_event, nullptr);
}

void LoopCloser::correct(Estimate* e) {
  e->T_world_odom = correction();
  e->T_world_camera = e->T_world_odom * e->T_world_camera;
  e->T_world_body = e->T_world_odom * e->T_world_body;
  e->v_world_body_mps = e->T_world_odom.linear() * e->v_world_body_mps;
  e->loop = take_correction();
}

std::optional<LoopRelocalization> LoopCloser::relocalize(api::Time t,
                                                         std::shared_ptr<const map::FrameFeatures> features) const {
  return impl_->relocalize(t, std::move(features), nullptr, {});
}

std::optional<LoopRelocalization> LoopCloser::relocalize(api::Time t, std::shared_ptr<const map::FrameFeatures> features,
                                                         const Eigen::Isometry3d& T_world_camera_prior,
                                                         const RelocalizationBounds& bounds) const {
  return impl_->relocalize(t, std::move(features), &T_world_camera_prior, bounds);
}

std::optional<LoopRelocalization> LoopCloser::Impl::relocalize(api::Time t,
                                                               std::shared_ptr<const map::FrameFeatures> features,
                                                               const Eigen::Isometry3d* T_world_camera_prior,
                                                               const RelocalizationBounds& bounds,
                                                               std::optional<api::Time> match_before) const {
  const Impl& s = *this;
  if (!features) return std::nullopt;
  std::size_t first = 0, count = 0, all = 0;
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    first = s.loaded_nodes;
    count = all = s.nodes.size();
    if (match_before) {
      while (count > first && !(s.nodes[count - 1].t < *match_before)) --count;
    }
  }
  if (count <= first) return std::nullopt;
  LoopKeyFrame frame;
  frame.id = s.detector_id(all);
  frame.t = t;
  frame.features = std::move(features);
  std::optional<LoopCandidate> found;
  {
    std::unique_lock<std::mutex> lock(s.detector_mutex, std::try_to_lock);
    if (!lock.owns_lock()) return std::nullopt;  // the loop thread is at work: try the next frame
    if (T_world_camera_prior) {
      // The detector keeps corrected, levelled poses: the prior goes there the same way.
      LoopDetector::RelocalizationPrior prior;
      {
        std::lock_guard<std::mutex> state(s.mutex);
        prior.T_world_camera = s.C_live * s.T_level_world * *T_world_camera_prior;
      }
      prior.max_distance_m = bounds.max_distance_m;
      prior.max_rotation_rad = bounds.max_rotation_rad;
      prior.search_distance_m = bounds.search_distance_m;
      prior.search_rotation_rad = bounds.search_rotation_rad;
      found = s.detector.relocalize(frame, s.detector_id(first), s.detector_id(count - 1), prior);
    } else {
      found = s.detector.relocalize(frame, s.detector_id(first), s.detector_id(count - 1));
    }
  }
  if (!found) return std::nullopt;
  LoopRelocalization r;
  r.match = s.node_of(found->match_id);
  r.inliers = found->inliers;
  r.T_match_camera = found->T_match_query;
  std::lock_guard<std::mutex> lock(s.mutex);
  if (r.match >= s.nodes.size()) return std::nullopt;
  r.match_t = s.nodes[r.match].t;
  r.match_source_id = s.nodes[r.match].source_id;
  // Where the pipeline's own frame had the matched keyframe.
  r.T_world_camera = s.T_world_level * s.level_camera(s.nodes[r.match].P_odom) * found->T_match_query;
  return r;
}

void LoopCloser::accept_relocalization(const LoopRelocalization& found, api::Time t,
                                       const Eigen::Isometry3d& T_world_camera) {
  Impl& s = *impl_;
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (found.match >= s.nodes.size()) return;
    Impl::PendingRelocalization p;
    p.match = found.match;
    p.T_match_frame = s.T_body_camera * found.T_match_camera * s.T_camera_body;
    p.P_odom_frame = s.level_body(T_world_camera);
    s.C_live = s.nodes[p.match].P_corr * p.T_match_frame * p.P_odom_frame.inverse();
    s.pending = p;
    // The next keyframe starts a new sequence, linked to the match by the relocalization.
    s.segment_start = s.nodes.size();
    ++s.stats.relocalizations;
  }
  s.publish(LoopCorrection::Kind::kRelocalization, t, found.match_t, found.inliers, found.T_match_camera);
}

void LoopCloser::relocalize_async(LoopKeyFrameInput frame) {
  Impl& s = *impl_;
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (s.finished) return;
    if (!s.options.synchronous) {
      // One probe waits at most: the newest (the older one's prior is staler).
      const auto waiting = std::find_if(s.queue.begin(), s.queue.end(), [](const Impl::Queued& q) { return q.relocalize_only; });
      if (waiting != s.queue.end()) {
        waiting->keyframe = std::move(frame);
        return;
      }
      if (s.queue.size() >= s.options.queue_capacity) {
        s.queue.pop_front();
        ++s.stats.keyframes_dropped;
      }
      s.queue.push_back({std::move(frame), true});
    }
  }
  if (s.options.synchronous) {
    std::lock_guard<std::mutex> work_lock(s.work_mutex);
    s.relocalize_frame(std::move(frame));
  } else {
    s.work.notify_one();
  }
}

void LoopCloser::finish() {
  Impl& s = *impl_;
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (s.finished) return;
    s.finished = true;
  }
  if (s.worker.joinable()) {
    s.drain();
    {
      std::lock_guard<std::mutex> lock(s.mutex);
      s.stop = true;
    }
    s.work.notify_all();
    s.worker.join();
  }
}

LoopCloserStats LoopCloser::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  LoopCloserStats st = impl_->stats;
  st.map_keyframes = impl_->loaded_nodes;
  st.nodes = impl_->nodes.size();
  return st;
}

MapSaveSummary LoopCloser::save_map(const std::filesystem::path& path) const {
  Impl& s = *impl_;  // the map is only read; the save's counters and the hand-over with the loop thread change
  std::lock_guard<std::mutex> one_save(s.save_mutex);
  const auto t0 = std::chrono::steady_clock::now();
  internal::MapContents map;
  map.vocabulary_fingerprint = s.vocabulary->fingerprint();
  map.camera = s.camera;
  map.T_body_camera = s.T_body_camera;
  {
    // The state between two keyframes: the loop thread finishes the one it is on (and then
    // waits for this copy); the tracking thread is not held up (add_keyframe() takes `mutex`
    // only). Features are shared, immutable; the words and poses are copied.
    {
      std::lock_guard<std::mutex> lock(s.mutex);
      ++s.snapshots_waiting;
    }
    {
      std::lock_guard<std::mutex> work_lock(s.work_mutex);
      map.nodes.reserve(s.nodes.size());
      for (const auto& n : s.nodes) {
        // Loaded keyframes keep the stamps of their own run.
        map.nodes.push_back({n.loaded ? n.file_t : n.t, n.P_corr, n.features, n.bow});
      }
      map.edges = s.edges;
    }
    {
      std::lock_guard<std::mutex> lock(s.mutex);
      --s.snapshots_waiting;
    }
    s.work.notify_all();
  }
  // A map saved after a map was loaded holds both runs; their stamps need not increase.
  for (std::size_t i = 1; i < map.nodes.size(); ++i) {
    if (map.nodes[i].t <= map.nodes[i - 1].t) map.nodes[i].t = api::Time::from_ns(map.nodes[i - 1].t.ns() + 1);
  }
  internal::write_map_file(path, map);
  MapSaveSummary out;
  out.keyframes = map.nodes.size();
  out.edges = map.edges.size();
  std::error_code ec;
  const std::uintmax_t bytes = std::filesystem::file_size(path, ec);
  out.bytes = ec ? 0 : bytes;
  out.milliseconds = ms_since(t0);
  std::lock_guard<std::mutex> lock(s.mutex);
  ++s.stats.map_saves;
  s.stats.map_saved_keyframes = out.keyframes;
  s.stats.map_saved_bytes = out.bytes;
  s.stats.map_save_ms = out.milliseconds;
  return out;
}

void LoopCloser::load_map(const std::filesystem::path& path) {
  Impl& s = *impl_;
  {
    std::lock_guard<std::mutex> lock(s.mutex);
    if (!s.nodes.empty() || !s.queue.empty() || s.busy) {
      throw std::logic_error("loop closer: load_map() after keyframes were added");
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  internal::MapContents map = internal::read_map_file(path);
  const auto fail = [&](const std::string& what) {
    throw std::runtime_error("map file " + path.string() + ": " + what);
  };
  if (map.vocabulary_fingerprint != s.vocabulary->fingerprint()) {
    fail("made with another vocabulary (its word ids mean nothing with this one)");
  }
  const auto& k = s.camera;
  if (std::abs(map.camera.fx - k.fx) > 1e-6 * k.fx || std::abs(map.camera.fy - k.fy) > 1e-6 * k.fy ||
      std::abs(map.camera.cx - k.cx) > 1e-3 || std::abs(map.camera.cy - k.cy) > 1e-3 || map.camera.width != k.width ||
      map.camera.height != k.height) {
    fail("made with another camera (" + std::to_string(map.camera.width) + "x" + std::to_string(map.camera.height) +
         ", fx " + std::to_string(map.camera.fx) + ")");
  }
  for (const auto& n : map.nodes) {
    for (const auto& [word, weight] : n.bow) {
      if (word >= s.vocabulary->size()) fail("corrupt (word id " + std::to_string(word) + " beyond the vocabulary)");
    }
  }
  std::vector<Impl::Node> nodes;
  nodes.reserve(map.nodes.size());
  const std::int64_t last_ns = map.nodes.empty() ? 0 : map.nodes.back().t.ns();
  {
    std::lock_guard<std::mutex> lock(s.detector_mutex);
    for (std::size_t i = 0; i < map.nodes.size(); ++i) {
      auto& mn = map.nodes[i];
      Impl::Node n;
      n.t = api::Time::from_ns(mn.t.ns() - last_ns - kLoadedStampOffsetNs);
      n.loaded = true;
      n.file_t = mn.t;
      n.P_odom = n.P_corr = mn.T_world_body;
      n.features = mn.features;
      n.bow = mn.bow;
      LoopKeyFrame lk;
      lk.id = static_cast<map::Id>(i);
      lk.t = n.t;
      lk.T_world_camera = s.level_camera(n.P_corr);
      lk.features = n.features;
      s.detector.insert(lk, n.bow);
      nodes.push_back(std::move(n));
    }
  }
  std::lock_guard<std::mutex> work_lock(s.work_mutex);
  std::lock_guard<std::mutex> lock(s.mutex);
  s.nodes = std::move(nodes);
  s.edges = std::move(map.edges);
  s.loaded_nodes = s.nodes.size();
  s.segment_start = s.nodes.size();
  s.localized = s.loaded_nodes == 0;
  s.stats.map_load_ms = ms_since(t0);
}

std::map<std::string, double> to_counters(const LoopCloserStats& s) {
  return {{"loop_keyframes", static_cast<double>(s.keyframes)},
          {"loop_keyframes_dropped", static_cast<double>(s.keyframes_dropped)},
          {"loops_accepted", static_cast<double>(s.loops_accepted)},
          {"loop_relocalizations", static_cast<double>(s.relocalizations)},
          {"loop_graph_optimizations", static_cast<double>(s.graph_optimizations)},
          {"loop_graph_max_ms", s.max_graph_ms},
          {"loop_keyframe_max_ms", s.max_keyframe_ms},
          {"map_keyframes_loaded", static_cast<double>(s.map_keyframes)},
          {"map_load_ms", s.map_load_ms},
          {"localized_in_map", s.localized_in_map ? 1.0 : 0.0},
          {"loop_map_keyframes", static_cast<double>(s.nodes)},
          {"map_saves", static_cast<double>(s.map_saves)},
          {"map_saved_keyframes", static_cast<double>(s.map_saved_keyframes)},
          {"map_saved_bytes", static_cast<double>(s.map_saved_bytes)},
          {"map_save_ms", s.map_save_ms},
          {"loop_rejected_no_candidate", static_cast<double>(s.no_candidate)},
          {"loop_rejected_not_consistent", static_cast<double>(s.not_consistent)},
          {"loop_rejected_too_few_matches", static_cast<double>(s.too_few_matches)},
          {"loop_rejected_geometry", static_cast<double>(s.geometry)},
          {"loop_rejected_implausible", static_cast<double>(s.implausible)},
          {"loop_geometric_loops", static_cast<double>(s.geometric_loops)},
          {"loop_geometric_keyframes", static_cast<double>(s.geometric_keyframes)},
          {"loop_geometric_icp_runs", static_cast<double>(s.geometric_icp_runs)},
          {"loop_geometric_max_ms", s.geometric_max_ms},
          {"loop_geometric_mean_ms",
           s.geometric_processed > 0 ? s.geometric_total_ms / static_cast<double>(s.geometric_processed) : 0.0},
          {"loop_geometric_cloud_bytes", static_cast<double>(s.geometric_cloud_bytes)},
          {"loop_geometric_rejected_no_cloud", static_cast<double>(s.geometric_no_cloud)},
          {"loop_geometric_rejected_no_candidate", static_cast<double>(s.geometric_no_candidate)},
          {"loop_geometric_rejected_icp", static_cast<double>(s.geometric_icp_failed)},
          {"loop_geometric_rejected_degenerate", static_cast<double>(s.geometric_degenerate)},
          {"loop_geometric_rejected_implausible", static_cast<double>(s.geometric_implausible)},
          {"loop_floor_loops", static_cast<double>(s.floor_loops)},
          {"loop_floor_keyframes", static_cast<double>(s.floor_keyframes)},
          {"loop_floor_alignments", static_cast<double>(s.floor_alignments)},
          {"loop_floor_rejected_mismatch", static_cast<double>(s.floor_mismatch)}};
}

std::shared_ptr<const Vocabulary> shared_default_vocabulary() {
  static std::mutex mutex;
  static std::weak_ptr<const Vocabulary> cached;
  std::lock_guard<std::mutex> lock(mutex);
  if (auto v = cached.lock()) return v;
  auto v = std::make_shared<const Vocabulary>(Vocabulary::load(default_vocabulary_path()));
  cached = v;
  return v;
}

}  // namespace slam::loop
