#pragma once
/// @file
/// The engine's facade: every pipeline (OMFF-SLAM, IMS-VSLAM, the odometry baseline) is a
/// slam::System. Samples go in through push(); one slam::Estimate per processed sample of the
/// pipeline's driving stream (camera frames for the visual pipelines, wheel samples for the
/// odometry) comes out through the callback given at construction, on the caller's thread of
/// push() unless the pipeline documents otherwise. Pipelines own their threads (local mapping,
/// sliding window); finish() drains and joins them.
///
/// Built by slam::create_system() (slam/system.hpp); the pipelines' headers are not needed by
/// callers.

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "api/samples.hpp"
#include "api/time.hpp"

namespace slam {

/// Where a pipeline stands.
enum class TrackingState : std::uint8_t {
  kNotInitialized,  ///< waiting for a usable first frame (or for motion, for the VIO)
  kInitializing,    ///< initialization under way (VIO: collecting frames)
  kTracking,        ///< the estimate is good
  kLost,            ///< tracking lost; the pose is a prediction until relocalized
};
const char* to_string(TrackingState state);

/// What was wrong with one input sample or frame; several may hold at once.
enum FrameIssue : std::uint32_t {
  kIssueNone = 0,
  kIssueNoDepth = 1u << 0,          ///< the frame has no depth (or none valid)
  kIssueBlackImage = 1u << 1,       ///< the color image carries no texture
  kIssueBadTimestamp = 1u << 2,     ///< duplicated or backwards stamp: the sample was skipped
  kIssueSizeMismatch = 1u << 3,     ///< an image size other than the calibration's: skipped
  kIssueFewFeatures = 1u << 4,      ///< too few features or matches to track
  kIssueImuGap = 1u << 5,           ///< IMU samples missing across the frame interval
  kIssueEncoderJump = 1u << 6,      ///< wheel angles jumped or wrapped: the sample was ignored
  kIssueInitFailed = 1u << 7,       ///< an initialization attempt failed (it is retried)
  kIssueOptimizerFailed = 1u << 8,  ///< the solver did not converge; the prediction was kept
  /// Tracked, but the camera fixed fewer than six directions of the pose: the wheel odometry
  /// carried the others (OMFF on a bare floor)
  kIssueWheelAided = 1u << 9,
  /// Initialized in motion without a gyro bias from the camera's rotations (too few tracks or
  /// too little parallax for too long): the bias is the rest's, or zero (VIO)
  kIssueInitBiasPrior = 1u << 10,
};
/// Human-readable, comma-separated names of the set bits ("no_depth,few_features").
std::string issues_to_string(std::uint32_t issues);

/// Time spent in one stage of the per-frame work (ms).
struct StageTime {
  const char* name = "";  ///< static string, e.g. "orb", "lines", "planes", "pose_opt"
  double ms = 0.0;
};

/// Number of features of each kind used for one frame.
struct FeatureCounts {
  int points = 0;      ///< extracted point features (ORB / KLT tracks)
  int lines = 0;       ///< extracted line segments
  int planes = 0;      ///< extracted planes
  int point_matches = 0;  ///< points matched to the map (inliers after optimization)
  int line_matches = 0;
  int plane_matches = 0;
  bool manhattan = false;  ///< a Manhattan frame was seen in this frame
};

/// A correction of the estimated trajectory by loop closure (issue 9, docs/loop.md): a verified
/// loop moved the past keyframes through the 4-DoF pose graph, a relocalization re-anchored a
/// lost pipeline in its map, or the pipeline localized itself in a map loaded from a file.
///
/// Poses are in the pipeline's world frame. A pipeline keeps estimating in its own frame (its
/// "odometry" frame); what it publishes is T_world_odom * its own pose. The correction event
/// says how each past keyframe's pose is corrected now, so that a consumer that kept the
/// published poses can redraw them (apply_loop_correction()).
struct LoopCorrection {
  enum class Kind : std::uint8_t {
    kLoop,            ///< a verified loop and a pose-graph optimization
    kRelocalization,  ///< tracking was lost and was re-anchored on a mapped place
    kMapLocalized,    ///< the first anchor in a map loaded from a file (--load-map)
  };
  Kind kind = Kind::kLoop;
  api::Time t;        ///< stamp of the keyframe (or frame) that found the place
  api::Time match_t;  ///< stamp of the matched keyframe (a loaded map's: its own run's clock)
  int inliers = 0;    ///< geometric verification inliers (PnP's, or ICP's for a depth-geometry loop)
  /// What found and verified the place: ORB place recognition (PnP), the depth's shape (ICP of
  /// the two keyframes' depth clouds) or the floor's texture (bird's-eye patches aligned).
  enum class Cue : std::uint8_t { kOrb, kDepth, kFloor };
  Cue cue = Cue::kOrb;
  /// The camera at `t` in the matched keyframe's camera frame, as verification measured it (a
  /// benchmark checks it against ground truth to count false loops).
  Eigen::Isometry3d T_match_camera = Eigen::Isometry3d::Identity();
  /// The correction now in force for the live estimate (and for every keyframe after the last
  /// one listed): T_world_odom.
  Eigen::Isometry3d T_world_odom = Eigen::Isometry3d::Identity();
  /// This run's keyframes, oldest first: stamp and the correction T_world_odom now applied to
  /// it. A pose estimated at time t is corrected by the correction of the last keyframe at or
  /// before t.
  std::vector<std::pair<api::Time, Eigen::Isometry3d>> keyframes;
};
const char* to_string(LoopCorrection::Kind kind);
/// "orb", "depth", "floor" (the --loops-out column and the JSON "cue").
const char* to_string(LoopCorrection::Cue cue);

/// The engine's output for one processed sample.
struct Estimate {
  api::Time t;
  TrackingState state = TrackingState::kNotInitialized;
  Eigen::Isometry3d T_world_body = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  Eigen::Vector3d v_world_body_mps = Eigen::Vector3d::Zero();  ///< velocity in world (m/s)
  double slip_factor = 1.0;           ///< phi_k of the paper's Eq. 9 (1: no slip)
  bool slipping = false;              ///< inside a detected slip interval
  double yaw_rate_diff_radps = 0.0;   ///< encoder minus gyro yaw rate (rad/s)
  Eigen::Vector3d gyro_bias_radps = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_bias_mps2 = Eigen::Vector3d::Zero();
  bool keyframe = false;              ///< this frame became a keyframe
  bool relocalized = false;           ///< tracking was regained at this frame
  std::uint32_t issues = kIssueNone;  ///< FrameIssue bits
  FeatureCounts features;
  double frame_ms = 0.0;              ///< tracking time of this frame, one thread (ms)
  std::vector<StageTime> stages;      ///< breakdown of frame_ms
  /// The loop closure's drift correction included in T_world_body and T_world_camera: the pose
  /// the pipeline estimated in its own frame is T_world_odom^-1 * T_world_body. Identity
  /// without loop closure or before the first loop.
  Eigen::Isometry3d T_world_odom = Eigen::Isometry3d::Identity();
  /// Set on the first estimate after a loop correction (null otherwise): what moved.
  std::shared_ptr<const LoopCorrection> loop;
};

/// `T_world_x`, a pose published at time `t` with the correction `T_world_odom_then` in it
/// (Estimate::T_world_odom), re-expressed with the keyframe corrections of `correction`: what
/// the pose is now believed to have been. Poses before the first listed keyframe take its
/// correction; with no keyframes listed, correction.T_world_odom.
Eigen::Isometry3d apply_loop_correction(const LoopCorrection& correction, api::Time t,
                                        const Eigen::Isometry3d& T_world_x, const Eigen::Isometry3d& T_world_odom_then);

using EstimateCallback = std::function<void(const Estimate&)>;

/// A detected slip interval, in the format of the simulator's slip.txt, with its peak.
struct SlipEvent {
  api::Time t_start;
  api::Time t_end;
  api::SlipInterval::Wheel wheel = api::SlipInterval::Wheel::kBoth;
  double peak_yaw_rate_diff_radps = 0.0;
};

class System {
 public:
  virtual ~System() = default;
  virtual void push(const api::ImageFrame& frame) = 0;
  virtual void push(const api::ImuSample& imu) = 0;
  virtual void push(const api::WheelSample& wheels) = 0;
  /// Processes what is queued, joins the pipeline's threads. No push() after it.
  virtual void finish() = 0;
  /// Slip intervals detected so far (pipelines without slip detection: none).
  virtual std::vector<SlipEvent> slip_events() const { return {}; }
  /// The pipeline's own counters by name (OMFF: the map's keyframes and landmarks, points made by
  /// triangulation); none by default. Any thread; a snapshot.
  virtual std::map<std::string, double> counters() const { return {}; }
  /// Writes the pipeline's map (loop closure's keyframes and pose graph) to `path` (through a
  /// temporary file and a rename); throws std::runtime_error when the pipeline has no loop
  /// closure or the file cannot be written. Any thread, also while the pipeline runs: the map is
  /// a consistent snapshot (the keyframes up to the one the loop-closure thread is on, the pose
  /// graph as last optimized; docs/loop.md "Map file"), the tracking thread is not held up, and
  /// pushes go on meanwhile. After finish(): the whole run. What the last save wrote is in
  /// counters() (map_saved_keyframes, map_saved_bytes, map_save_ms); loop_map_keyframes is what
  /// a save would write now.
  virtual void save_map(const std::string& path) const;
  /// The pipeline's name as slam_run's --pipeline takes it.
  virtual std::string name() const = 0;
};

}  // namespace slam
