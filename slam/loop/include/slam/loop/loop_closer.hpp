#pragma once
/// @file
/// Loop closure for a pipeline (paper section 3.2; docs/loop.md, "Loop closer"): keyframes go
/// in from the tracking thread, a loop-closure thread detects revisits (LoopDetector), adds the
/// verified loops to the 4-DoF pose graph of all keyframes and optimizes it, and the pipeline
/// reads back the drift correction T_world_odom to apply to what it publishes, plus a
/// LoopCorrection event per change for the dashboard. Also relocalization of a lost pipeline in
/// the whole map, and the map file (save_map / load_map).
///
/// Frames: the pipeline keeps estimating in its own world frame ("odometry" frame: it is never
/// moved); the loop closer's world is the same frame corrected by the graph. The pose graph
/// needs a frame whose z axis is vertical: `T_level_world` gives the pipeline's world in one
/// (IMS: identity, gravity is its z; OMFF: its world is its first camera frame, so
/// T_body_camera, with the body level at the start).
///
/// Threads: add_keyframe(), correction(), take_correction(), relocalize(),
/// accept_relocalization() and stats() may be called from the tracking thread while the
/// loop-closure thread works; add_keyframe() never waits for the loop thread (a full queue drops
/// its oldest keyframe, counted). relocalize() only tries when the loop thread is not using the
/// detector (it returns nothing otherwise, so tracking is never held up). save_map() may be
/// called from any thread meanwhile (a consistent snapshot, see there). With `synchronous`,
/// keyframes are processed inside add_keyframe() (repeatable runs, tests).

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "api/time.hpp"
#include "slam/core/system.hpp"
#include "slam/loop/geometric_loop_detector.hpp"
#include "slam/loop/loop_detector.hpp"
#include "slam/loop/pose_graph.hpp"
#include "slam/loop/vocabulary.hpp"
#include "slam/map/map.hpp"

namespace slam::loop {

struct LoopCloserOptions {
  /// The detector's options, but candidates down to 0.3 of the best score are verified (the
  /// detector's default is 0.75): on a floor whose tiles repeat, a look-alike place often
  /// outscores the right one (on in_ge_quad's return to the start: 0.172 against 0.073), and the
  /// drift-plausibility check refuses it; the right one must still get its turn.
  /// And the drift bound is capped at 0.5 m (LoopDetectorOptions::max_correction_cap_m): a
  /// drift beyond it is not closed, a look-alike beyond it not accepted.
  LoopDetectorOptions detector = [] {
    LoopDetectorOptions o;
    o.relative_score = 0.3;
    o.max_correction_cap_m = 0.5;
    return o;
  }();
  PoseGraphOptions graph;
  /// Depth-geometry loops (GeometricLoopDetector, docs/loop.md "Depth-geometry loops"): for a
  /// keyframe with a depth image that ORB gave no loop, ICP against the older keyframes near
  /// its corrected pose; the drift bound and the near-in-time rules are the detector's above.
  /// (default: on)
  bool geometric_loops = true;
  /// Floor-texture loops within the geometric cue (docs/loop.md "Floor-texture loops"): a
  /// keyframe with a colour image keeps a bird's-eye patch of the floor ahead; where the depth
  /// fixes no pose (the floor alone), the patches of the two keyframes are aligned. Needs
  /// geometric_loops. (default: on)
  bool floor_loops = true;
  GeometricLoopOptions geometric;
  /// Sequential edges link each keyframe to this many before it (VINS-Mono: 4). (default: 4)
  int sequential_neighbours = 4;
  /// Keyframes waiting for the loop thread at most; beyond, the oldest is dropped. (default: 10)
  std::size_t queue_capacity = 10;
  /// Process keyframes inside add_keyframe() (no thread). (default: false)
  bool synchronous = false;
  /// The pipeline's world frame in a frame with a vertical z axis (see the file comment).
  Eigen::Isometry3d T_level_world = Eigen::Isometry3d::Identity();
  /// Keyframes given as images (IMS): ORB features extracted on the loop thread, this many.
  /// (default: 1000, OMFF's)
  int orb_features = 1000;
  /// After a map is loaded, this run is anchored in it when this many consecutive keyframes
  /// relocalize in the loaded keyframes with corrections that agree within the tolerances
  /// below (a look-alike place rarely agrees twice). (default: 2, 0.2 m, 0.1 rad)
  int map_anchor_consistency = 2;
  double map_anchor_tolerance_m = 0.2;
  double map_anchor_tolerance_rad = 0.1;
};

/// How far from a relocalization prior the relocalized camera may be (LoopDetector::
/// RelocalizationPrior's bounds). A pipeline widens them with what its odometry may have drifted
/// since the loss; past about half the floor texture's period (1.2 m in the simulator) a
/// look-alike tile would fit, so keep them at or under the defaults.
struct RelocalizationBounds {
  double max_distance_m = 0.5;    ///< (default: 0.5 m)
  double max_rotation_rad = 0.3;  ///< (default: 0.3 rad)
  /// The matching window (LoopDetector::RelocalizationPrior::search_*). (default: 0.1 m, 0.05 rad)
  double search_distance_m = 0.1;
  double search_rotation_rad = 0.05;
};

/// The bounds for a prior carried on by odometry since the loss: 0.2 m + 5% of the distance
/// travelled, 0.05 rad + 5% of the turn + 0.01 rad per metre, capped at the defaults (0.5 m,
/// 0.3 rad); the matching window 0.05 m + 2% of the distance, 0.02 rad + 2% of the turn +
/// 0.005 rad per metre, within those. Wheels and gyro (or IMU and wheels) drift far less on the simulator's floors
/// without slip (2-4 mm over a 7 s cover, bench/RESULTS.md); beyond the caps the prior cannot
/// tell a floor tile from its neighbour (1.2 m) and the frame is better left lost. Non-finite
/// input gives zero bounds (nothing is accepted).
RelocalizationBounds relocalization_bounds(double travelled_m, double turned_rad);

/// A keyframe for loop closure.
struct LoopKeyFrameInput {
  api::Time t;
  /// The pipeline's own estimate (its odometry frame, without any loop correction).
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  /// ORB features (undistorted pixels, depth where known, descriptors), when the pipeline has
  /// them (OMFF); null: extracted from `image` on the loop thread (IMS).
  std::shared_ptr<const map::FrameFeatures> features;
  /// IMS: the image (colour and depth). OMFF, with `features`: the same images, for the depth
  /// cloud and the floor patch of the geometric cue (sharing the pixels, nothing is copied on
  /// the tracking thread).
  api::ImageFrame image;
  /// Tracking was lost since the previous keyframe and the pipeline's pose jumped (it
  /// re-initialized): no sequential edge links this keyframe to the ones before.
  bool after_loss = false;
  /// The pipeline's own id of the keyframe (OMFF: its map's), returned by relocalize().
  map::Id source_id = map::kNoId;
  /// relocalize_async() only: how far from T_world_camera (the prior) the place may be; with
  /// `no_prior`, T_world_camera is no prior at all (after a kidnap) and the detector's rules
  /// without one apply (the off-plane rule).
  RelocalizationBounds prior_bounds;
  bool no_prior = false;
  /// relocalize_async() only: when set, only keyframes stamped before it are searched (those of
  /// before a loss: the keyframes made since, from a pose carried through the loss, must not
  /// re-anchor the frame on themselves).
  std::optional<api::Time> match_before;
};

/// Where relocalization put a lost frame.
struct LoopRelocalization {
  /// The camera in the pipeline's odometry frame, consistent with the matched keyframe's own
  /// estimate (so that a pipeline can track on against the landmarks it made there).
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  std::size_t match = 0;  ///< the matched node
  map::Id match_source_id = map::kNoId;  ///< the matched keyframe's LoopKeyFrameInput::source_id
  api::Time match_t;
  int inliers = 0;
  /// The frame's camera in the matched keyframe's camera frame, as PnP measured it.
  Eigen::Isometry3d T_match_camera = Eigen::Isometry3d::Identity();
};

struct LoopCloserStats {
  std::size_t keyframes = 0;            ///< processed by the loop thread (this run)
  std::size_t keyframes_dropped = 0;    ///< dropped from a full queue
  std::size_t loops_accepted = 0;       ///< verified loops added to the graph
  std::size_t relocalizations = 0;      ///< accepted relocalizations
  std::size_t graph_optimizations = 0;
  double last_graph_ms = 0.0, max_graph_ms = 0.0;  ///< pose-graph solve time (wall, ms)
  double max_keyframe_ms = 0.0;         ///< detection time of the slowest keyframe (wall, ms)
  /// Keyframes by how far their best candidate got (LoopDetector::last_rejection()).
  std::size_t no_candidate = 0, not_consistent = 0, too_few_matches = 0, geometry = 0, implausible = 0;
  std::size_t map_keyframes = 0;        ///< keyframes loaded from a map file
  double map_load_ms = 0.0;             ///< load_map(): reading, checking and indexing (wall, ms)
  bool localized_in_map = false;        ///< anchored in the loaded map (false: no map loaded)
  std::size_t nodes = 0;                ///< keyframes in the map now (loaded + this run's): what save_map() writes
  std::size_t map_saves = 0;            ///< save_map() calls that wrote their file
  std::size_t map_saved_keyframes = 0;  ///< keyframes the last save_map() wrote
  std::uintmax_t map_saved_bytes = 0;   ///< size of the file the last save_map() wrote (bytes)
  double map_save_ms = 0.0;             ///< the last save_map(): snapshot and file (wall, ms)
  /// Depth-geometry loops (also counted in loops_accepted), and what the geometric cue did:
  /// keyframes whose depth cloud has structure (the others are not kept), ICP verifications,
  /// keyframes by how far their best candidate got, the time per keyframe (cloud + candidates
  /// + ICP, wall ms) and the memory of the clouds kept (bytes).
  std::size_t geometric_loops = 0;
  std::size_t geometric_keyframes = 0;
  std::size_t geometric_icp_runs = 0;
  std::size_t geometric_no_cloud = 0, geometric_no_candidate = 0, geometric_icp_failed = 0, geometric_degenerate = 0,
              geometric_implausible = 0;
  double geometric_max_ms = 0.0, geometric_total_ms = 0.0;
  std::size_t geometric_processed = 0;  ///< keyframes the geometric cue looked at (mean = total_ms / this)
  std::size_t geometric_cloud_bytes = 0;  ///< the clouds' and floor patches' memory
  /// Floor-texture loops (counted in loops_accepted too, not in geometric_loops), floor patches
  /// kept, alignments tried, and keyframes whose furthest candidate was a floor-only pair that
  /// did not align.
  std::size_t floor_loops = 0, floor_keyframes = 0, floor_alignments = 0, floor_mismatch = 0;
};

/// What LoopCloser::save_map() wrote.
struct MapSaveSummary {
  std::size_t keyframes = 0;  ///< nodes in the file
  std::size_t edges = 0;      ///< pose-graph edges in the file
  std::uintmax_t bytes = 0;   ///< file size (bytes)
  double milliseconds = 0.0;  ///< snapshot and writing (wall, ms)
};

class LoopCloser {
 public:
  /// Throws std::invalid_argument for a null or empty vocabulary, bad intrinsics or options.
  LoopCloser(std::shared_ptr<const Vocabulary> vocabulary, const api::Calibration& calibration,
             const LoopCloserOptions& options = {});
  ~LoopCloser();
  LoopCloser(const LoopCloser&) = delete;
  LoopCloser& operator=(const LoopCloser&) = delete;

  /// Queues a keyframe (see the file comment). Stamps must increase; an older one is ignored.
  void add_keyframe(LoopKeyFrameInput keyframe);
  /// The drift correction to apply now: published pose = correction() * the pipeline's pose.
  Eigen::Isometry3d correction() const;
  /// The correction event made since the last call, or null.
  std::shared_ptr<const LoopCorrection> take_correction();
  /// What a pipeline does to each estimate it publishes: the poses (and velocity) corrected by
  /// correction(), Estimate::T_world_odom set, Estimate::loop = take_correction().
  void correct(Estimate* estimate);

  /// A lost frame's place in the map, from the whole keyframe database (any keyframe, including
  /// a loaded map's), or nothing (no place verified, or the loop thread busy). Does not change
  /// anything: the pipeline calls accept_relocalization() once it tracks again from there.
  std::optional<LoopRelocalization> relocalize(api::Time t, std::shared_ptr<const map::FrameFeatures> features) const;
  /// As above with a prior: where the pipeline's odometry puts the camera (its own frame), e.g.
  /// the wheel odometry carried on through the loss; only places within 0.5 m / 0.3 rad of it
  /// count, and a view of one plane only may then relocalize (the prior tells its look-alikes
  /// apart).
  std::optional<LoopRelocalization> relocalize(api::Time t, std::shared_ptr<const map::FrameFeatures> features,
                                               const Eigen::Isometry3d& T_world_camera_prior,
                                               const RelocalizationBounds& bounds = {}) const;
  /// The pipeline tracks again at `T_world_camera` (its odometry frame) after `found`: the
  /// correction becomes the one that puts this frame where the match says, and the next
  /// keyframe is linked to the matched one. Emits a kRelocalization event.
  void accept_relocalization(const LoopRelocalization& found, api::Time t, const Eigen::Isometry3d& T_world_camera);

  /// For a pipeline that keeps its own pose while lost (IMS: the IMU's prediction): relocalizes
  /// `frame` (features, or the image to extract them from) on the loop thread, with the frame's
  /// own pose (frame.T_world_camera, the prediction through the loss) as the prior, and, when a
  /// place is verified, accepts it with that pose. Queued as keyframes are; does not add the
  /// frame to the map. At most one such frame waits: a newer one takes its place in the queue.
  void relocalize_async(LoopKeyFrameInput frame);

  /// Processes what is queued and joins the loop thread; add_keyframe() after it is ignored.
  void finish();
  LoopCloserStats stats() const;

  /// Writes keyframes (pose, keypoints with depth and descriptors, BoW words), the pose graph's
  /// edges and the vocabulary's fingerprint to `path` (versioned, checksummed; docs/loop.md
  /// "Map file"), through a temporary file and a rename. Any thread, any time, also while
  /// keyframes come in: the snapshot is the state between two keyframes (the loop thread
  /// finishes the one it is on, then waits for the copy); the tracking thread never waits for
  /// it (in synchronous mode: for the copy); the file is written outside every lock. One save
  /// at a time. Throws std::runtime_error when it cannot write.
  MapSaveSummary save_map(const std::filesystem::path& path) const;
  /// Reads a map before the first keyframe: its keyframes join the database and the graph, held
  /// fixed, and this run localizes itself in it (LoopCorrection kMapLocalized). Throws
  /// std::runtime_error naming the file and the fault (not a map, another version, truncated,
  /// corrupt, another vocabulary or camera) and leaves the loop closer as it was;
  /// std::logic_error after keyframes were added.
  void load_map(const std::filesystem::path& path);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The stats as System::counters() entries: loop_keyframes, loop_keyframes_dropped,
/// loops_accepted, loop_relocalizations, loop_graph_optimizations, loop_graph_max_ms,
/// loop_keyframe_max_ms, map_keyframes_loaded, map_load_ms, localized_in_map (0/1),
/// loop_map_keyframes (LoopCloserStats::nodes), map_saves, map_saved_keyframes, map_saved_bytes,
/// map_save_ms, and the rejections
/// loop_rejected_{no_candidate,not_consistent,too_few_matches,geometry,implausible}; the geometric
/// cue's loop_geometric_{loops,keyframes,icp_runs,max_ms,mean_ms,cloud_bytes} and
/// loop_geometric_rejected_{no_cloud,no_candidate,icp,degenerate,implausible}; the floor
/// texture's loop_floor_{loops,keyframes,alignments,rejected_mismatch}.
std::map<std::string, double> to_counters(const LoopCloserStats& stats);

/// The shipped vocabulary (default_vocabulary_path()), loaded once per process and shared.
/// Throws std::runtime_error as Vocabulary::load does.
std::shared_ptr<const Vocabulary> shared_default_vocabulary();

}  // namespace slam::loop
