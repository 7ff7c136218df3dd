#pragma once
/// @file
/// Loop detection over a stream of keyframes: a place-recognition query in the keyframe
/// database, temporal consistency over consecutive keyframes (DBoW2's islands), and geometric
/// verification with a minimum inlier count: PnP RANSAC from the candidate's depth-backed points
/// to the query's keypoints, or, where the candidate has too few of them, the essential matrix
/// with triangulation and a metric scale from the depth there is or from tracking. Emits
/// verified loops with the relative camera pose, for the 4-DoF pose graph (pose_graph.hpp).
/// Run for a pipeline by LoopCloser (loop_closer.hpp, docs/loop.md).
///
/// Threads: one owner (the loop-closure thread) calls process(); not synchronized. OpenCV stays
/// inside the library.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "api/calibration.hpp"
#include "api/time.hpp"
#include "slam/loop/keyframe_database.hpp"
#include "slam/loop/vocabulary.hpp"
#include "slam/map/map.hpp"

namespace slam::loop {

/// What loop detection needs of a keyframe: its stamp, its pose as tracking estimated it, and
/// its point features (undistorted pixels with depth where the sensor had it, ORB descriptors).
struct LoopKeyFrame {
  map::Id id = map::kNoId;  ///< increasing along the trajectory
  api::Time t;
  Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
  std::shared_ptr<const map::FrameFeatures> features;
};

struct LoopDetectorOptions {
  KeyFrameDatabaseOptions database;  ///< candidates and what counts as near in time / id
  /// A candidate must be seen by this many consecutive keyframes, each time within
  /// island_id_radius ids of where the previous query saw it, before it is verified. (default:
  /// 3, as ORB-SLAM)
  int consistency = 3;
  map::Id island_id_radius = 3;  ///< (default: 3 keyframes)
  /// Geometric consistency, for a revisit too short for temporal consistency (the last
  /// keyframes of a run back at its start): the best neighbour_check_candidates candidates that
  /// are not yet consistent are verified (PnP and the drift check), and accepted when at least
  /// neighbour_consistency of the query's consistency - 1 previous keyframes also verify against
  /// the candidate or a keyframe within island_id_radius of it, asking for the same correction
  /// (within neighbour_agreement_m and _rad). As ORB-SLAM3 checks a candidate with the query's
  /// covisible keyframes. Not within `consistency` keyframes after an accepted loop (a revisit
  /// that goes on closes its next loops by temporal consistency). 0: temporal consistency only.
  /// (default: 1, 2, 0.1 m, 0.05 rad)
  int neighbour_consistency = 1;
  std::size_t neighbour_check_candidates = 2;
  double neighbour_agreement_m = 0.1;
  double neighbour_agreement_rad = 0.05;
  /// Candidates whose score is below this fraction of the best candidate's are ignored (DBoW2's
  /// candidate filtering). (default: 0.75)
  double relative_score = 0.75;
  /// Descriptor matching for verification: Hamming threshold (bits) and ratio. (default: 50, 0.8)
  int max_hamming = 50;
  float ratio = 0.8f;
  /// Candidate points with depth in [min, max] make the 3D side of PnP (m). (default: 0.2, 6)
  double min_depth_m = 0.2;
  double max_depth_m = 6.0;
  int ransac_iterations = 200;          ///< EPnP RANSAC iterations (default: 200)
  double ransac_reprojection_px = 3.0;  ///< inlier threshold (px) (default: 3)
  int min_inliers = 30;                 ///< a loop needs this many PnP inliers (default: 30)
  /// The inliers' bounding box in the query image must cover this fraction of the image: a
  /// handful of clustered points is degenerate. (default: 0.05)
  double min_inlier_area_fraction = 0.05;
  /// ... and at least this many of them must lie off the plane that holds most of them (further
  /// than off_plane_distance_m; the plane fitted with plane_threshold_m): inliers on one plane
  /// only (a floor seen by a tilted camera) fix the pose up to the symmetries of the plane's
  /// texture, and real floors repeat (tiles, carpets; the simulator's floor every 1.2 m): PnP then
  /// verifies a look-alike place with hundreds of inliers. For loops, where the drift check
  /// refuses look-alikes beyond the plausible drift, and the tilted camera often sees the floor
  /// alone, off by default (0); for relocalization, which has no drift check, 10. (0.03 m, 0.10 m)
  int min_off_plane_inliers = 0;
  int relocalization_min_off_plane_inliers = 10;
  double plane_threshold_m = 0.03;
  double off_plane_distance_m = 0.10;
  /// Plausible drift: the loop's correction (where PnP puts the query camera relative to the
  /// match, against where tracking put it) must stay within floor + fraction * the path the
  /// camera travelled between the two keyframes. Geometry alone cannot refuse a place that looks
  /// exactly like another (the simulator's floor tiles repeat every 1.2 m and the camera looks
  /// down at the floor: PnP finds hundreds of inliers there); the tracking estimate can. (default: 0.3 m, 0.01, 0.35 rad)
  double max_correction_floor_m = 0.3;
  double max_correction_fraction = 0.01;
  /// ... and never more than this (m): on a long run floor + fraction * path grows past the
  /// repetition distance of a tiled floor (od_spacious, 130 m: a bound of 1.6 m let two
  /// look-alikes 2 m off through). (default: no cap; the LoopCloser sets 0.5)
  double max_correction_cap_m = 1e9;
  double max_rotation_correction_rad = 0.35;
  /// relocalize(): candidates verified at most, and the PnP inliers needed. (default: 5, 50)
  std::size_t relocalization_candidates = 5;
  int relocalization_min_inliers = 50;
  /// ... and with a RelocalizationPrior, whose matching window and bounds already rule the
  /// look-alikes out: the floor ahead of a tilted camera matches across a few decimetres of
  /// forward motion with 30-60 guided matches only (in_ge_quad). (default: 25)
  int relocalization_prior_min_inliers = 25;
  /// ... and, with a prior, the points of up to this many keyframes nearest to it (within its
  /// max_keyframe_distance_m / _angle_rad) are matched at once, in the world frame, each within
  /// the search window where the prior projects it, and PnP runs on the union (ORB-SLAM3's
  /// local-map search after a relocalization candidate): a view between keyframes, or farther
  /// from each than one keyframe's points match, has enough matches in the union (needs no
  /// place-recognition score either). The result with the most inliers, this or a single
  /// keyframe's, is taken. 0: single keyframes only. (default: 8)
  std::size_t relocalization_local_keyframes = 8;

  /// Verification without depth: when fewer than min_inliers of the query's descriptor matches
  /// land on candidate points with depth in [min_depth_m, max_depth_m] (depth missing, or beyond
  /// range outdoors), the essential matrix (5-point RANSAC on normalized keypoints) and
  /// recoverPose give the rotation and the direction of the translation; min_inliers inliers
  /// that triangulate in front of both cameras are needed. false: such candidates never verify.
  /// (default: true)
  bool essential_fallback = true;
  double essential_threshold_px = 1.0;  ///< RANSAC epipolar threshold (px) (default: 1)
  /// The median triangulation angle of the inliers must reach this: without parallax the
  /// translation's direction is noise. Matches a pure rotation explains (Kabsch on the rays)
  /// are refused as well. (default: 0.02 rad, 1.1 deg)
  double min_parallax_rad = 0.02;
  /// A planar scene makes the essential matrix ambiguous: refused when one homography (RANSAC,
  /// within twice essential_threshold_px, as the inliers are kept) explains this fraction of
  /// the inliers. (default: 0.85)
  double max_planar_fraction = 0.85;
  /// The translation's length: the median ratio of measured depth (either keyframe, in [min,
  /// max] depth) to triangulated depth over at least min_scale_points inliers whose ratios agree
  /// within max_scale_spread (median absolute deviation / median); failing that, the length of
  /// tracking's relative pose (not in relocalize(), which has none), between
  /// min_tracked_baseline_m and max_tracked_baseline_m: with tracking's length a look-alike
  /// place along the direction of travel passes the drift check (in_alias without depth: 5
  /// false loops between rooms with the odometry 0.3 m off), so only short baselines, as a
  /// revisit from nearly the same viewpoint has, are taken. (default: 5, 0.1, 0.05 m, 1.0 m)
  int min_scale_points = 5;
  double max_scale_spread = 0.1;
  double min_tracked_baseline_m = 0.05;
  double max_tracked_baseline_m = 1.0;
};

/// How a loop's relative pose was measured.
enum class LoopGeometry {
  kPnP,                    ///< PnP on the match keyframe's depth-backed points
  kEssentialDepthScale,    ///< essential matrix, translation length from measured depth
  kEssentialTrackedScale,  ///< essential matrix, translation length from tracking's relative pose
  kDepthIcp,               ///< point-to-plane ICP of the two keyframes' depth (GeometricLoopDetector)
  kFloorTexture,           ///< the floor's texture seen by both (GeometricLoopDetector, floor_texture.hpp)
};

/// A verified loop: keyframe `query_id` sees the place of the older keyframe `match_id`.
struct LoopCandidate {
  map::Id query_id = map::kNoId;
  map::Id match_id = map::kNoId;
  double score = 0.0;  ///< BoW L1 score
  int matches = 0;     ///< descriptor matches tried in PnP
  int inliers = 0;     ///< PnP inliers
  /// The query camera's pose in the matched keyframe's camera frame, from PnP (the loop edge
  /// measurement: T_match_query = T_world_match^-1 T_world_query without drift).
  Eigen::Isometry3d T_match_query = Eigen::Isometry3d::Identity();
  LoopGeometry geometry = LoopGeometry::kPnP;
  /// Essential-matrix loops: the inliers' median triangulation angle (rad); 0 for PnP.
  double parallax_rad = 0.0;
};

/// Why process() gave no loop, for statistics.
enum class LoopRejection {
  kNone,           ///< a loop was accepted
  kNoCandidate,    ///< no database candidate (empty, all too near, or scores too low)
  kNotConsistent,  ///< candidates not yet seen by enough consecutive keyframes
  kTooFewMatches,  ///< fewer descriptor matches than min_inliers
  kGeometry,       ///< PnP / essential matrix failed, too few inliers, or degenerate (inliers
                   ///< clustered, too little parallax, no consistent scale)
  kImplausible,    ///< verified, but the correction is beyond plausible drift
  // (in the order of how far a candidate got: last_rejection() reports the furthest)
};

class LoopDetector {
 public:
  /// `camera`: the pinhole intrinsics of the undistorted keypoints (distortion ignored). Throws
  /// std::invalid_argument for a null or empty vocabulary, bad intrinsics or options.
  LoopDetector(std::shared_ptr<const Vocabulary> vocabulary, const api::CameraIntrinsics& camera,
               const LoopDetectorOptions& options = {});
  ~LoopDetector();
  LoopDetector(const LoopDetector&) = delete;
  LoopDetector& operator=(const LoopDetector&) = delete;

  /// Queries with `keyframe`, then adds it to the database. Returns the verified loop, if any.
  /// A keyframe without features is added with an empty vector and finds nothing. Throws
  /// std::invalid_argument for an id not above the previous one's.
  std::optional<LoopCandidate> process(const LoopKeyFrame& keyframe);

  /// Relocalization for a frame whose tracking is lost: the best database candidates (any
  /// keyframe, no temporal consistency, no drift check, since there is no tracked pose) verified
  /// by PnP with relocalization_min_inliers. The frame is not added. The camera is at
  /// T_world_match * T_match_query in the map. Beware look-alike places: only the inlier count
  /// stands between a repeated texture and a wrong anchor (docs/loop.md); where there is any
  /// idea of the pose, use the overload with a RelocalizationPrior.
  std::optional<LoopCandidate> relocalize(const LoopKeyFrame& frame) const;
  /// As above, among the keyframes with ids in [min_id, max_id] only (a loaded map's, or this
  /// run's).
  std::optional<LoopCandidate> relocalize(const LoopKeyFrame& frame, map::Id min_id, map::Id max_id) const;

  /// Adds a keyframe to the database without querying (a map loaded from a file), with its
  /// BowVector when known (empty: computed from the features). Throws std::invalid_argument for
  /// an id not above the previous one's.
  void insert(const LoopKeyFrame& keyframe, BowVector bow = {});
  /// Moves a stored keyframe (the pose graph corrected it), so that the drift-plausibility check
  /// compares corrected poses; unknown ids are ignored.
  void set_pose(map::Id id, const Eigen::Isometry3d& T_world_camera);

  /// A rough idea of where the camera is, for relocalize(frame, prior): e.g. the last tracked
  /// pose carried on by the wheel odometry since the loss.
  struct RelocalizationPrior {
    Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
    double max_distance_m = 0.5;    ///< how far the relocalized camera may be from it (default: 0.5 m)
    double max_rotation_rad = 0.3;  ///< and how far turned (default: 0.3 rad)
    /// Only keyframes whose camera is within this distance of the prior's and whose optical
    /// axis is within this angle of its are candidates (before the best
    /// relocalization_candidates by score are verified): on a floor whose texture repeats, the
    /// look-alike places far away outscore the right one, which then never gets verified.
    /// (default: 3 m, 1.0 rad: the tilted camera sees the floor 1-3 m ahead)
    double max_keyframe_distance_m = 3.0;
    double max_keyframe_angle_rad = 1.0;
    /// Where the keyframe has depth, its points are matched only within the window where the
    /// prior projects them, as wide as this much error in the prior moves them (a translation
    /// error e moves a point at depth z by f e / z px, a rotation error r by about f r): on a
    /// floor whose texture repeats, the window holds one copy of a pattern, and the prior picks
    /// the place. Too small for the prior's real error: no relocalization (the safe side).
    /// (default: 0.1 m, 0.05 rad)
    double search_distance_m = 0.1;
    double search_rotation_rad = 0.05;
  };
  /// relocalize(frame), keeping only candidates whose relocalized camera (T_world_match *
  /// T_match_query) lies within the prior's bounds: in a world of look-alike places (in_alias:
  /// without a prior 86 of 90 relocalizations there land in the wrong room or tile) the prior
  /// is what tells them apart, as the drift check does for loops. The prior also gives the
  /// essential-matrix path its scale where there is no depth.
  std::optional<LoopCandidate> relocalize(const LoopKeyFrame& frame, const RelocalizationPrior& prior) const;
  /// Both: the prior, among the ids in [min_id, max_id]. With a prior the off-plane rule
  /// (relocalization_min_off_plane_inliers) is not applied: the prior does its work.
  std::optional<LoopCandidate> relocalize(const LoopKeyFrame& frame, map::Id min_id, map::Id max_id,
                                          const RelocalizationPrior& prior) const;

  /// Why the last process() gave what it gave.
  LoopRejection last_rejection() const { return last_rejection_; }
  const KeyFrameDatabase& database() const { return database_; }

 private:
  struct Stored;
  struct Island {
    map::Id center = map::kNoId;
    int count = 0;
  };
  // T_match_query_tracked: tracking's relative pose (a scale for the essential-matrix path), none
  // in relocalize() without a prior. `guide` (relocalization with a prior: its bounds): the
  // descriptors are matched only within the window where the prior projects each point.
  std::optional<LoopCandidate> verify(const LoopKeyFrame& query, const Stored& match, double score, int min_inliers,
                                     int min_off_plane,
                                     const std::optional<Eigen::Isometry3d>& T_match_query_tracked,
                                     LoopRejection* why, const RelocalizationPrior* guide = nullptr) const;
  std::optional<LoopCandidate> verify_essential(const LoopKeyFrame& query, const Stored& match, int min_inliers,
                                               const std::optional<Eigen::Isometry3d>& T_match_query_tracked,
                                               LoopRejection* why) const;
  // verify() and the drift check of the stored keyframe query_index against match; reports
  // the reason of a refusal to note, and the correction the loop asks for.
  std::optional<LoopCandidate> verify_plausible(std::size_t query_index, const Stored& match, double score,
                                               Eigen::Isometry3d* correction,
                                               const std::function<void(LoopRejection)>& note) const;
  // Whether the newest keyframe's predecessors see the place of match_id with the same correction.
  bool neighbours_agree(map::Id match_id, const Eigen::Isometry3d& correction) const;
  const Stored* find(map::Id id) const;
  std::optional<LoopCandidate> relocalize_near(const LoopKeyFrame& frame, const RelocalizationPrior* prior,
                                              map::Id min_id, map::Id max_id) const;
  // The prior's local map: the points of the keyframes nearest to it matched in its search
  // window, one PnP over them all; the match is the keyframe with the most inliers.
  std::optional<LoopCandidate> relocalize_local_map(const LoopKeyFrame& frame, const RelocalizationPrior& prior,
                                                   map::Id min_id, map::Id max_id) const;

  std::shared_ptr<const Vocabulary> vocabulary_;
  api::CameraIntrinsics camera_;
  LoopDetectorOptions options_;
  KeyFrameDatabase database_;
  std::vector<Stored> keyframes_;  // by insertion; ids increase
  std::vector<Island> islands_;    // consistency of the previous query's candidates
  LoopRejection last_rejection_ = LoopRejection::kNone;
  int keyframes_since_loop_ = 1 << 20;  // process() calls since the last accepted loop
};

/// Whether `offset` (a pose against the one it should be near) moves at most `max_distance_m`
/// and turns at most `max_rotation_rad`; non-finite offsets are refused.
bool offset_within(const Eigen::Isometry3d& offset, double max_distance_m, double max_rotation_rad);

/// The camera path length (m) at a keyframe at `T_world_camera`, `previous_path_m` having been
/// the path at the previous keyframe at `T_world_previous`: what the drift bound's "travelled"
/// counts. A step between non-finite poses adds nothing (the loops of such a keyframe fail the
/// drift check, whose comparisons refuse NaN).
double path_after(double previous_path_m, const Eigen::Isometry3d& T_world_previous,
                  const Eigen::Isometry3d& T_world_camera);
/// The drift bound (m) of `o`: how far a loop's correction may move the query camera after the
/// camera travelled `travelled_m` since the matched keyframe (floor + fraction * path, capped).
double max_correction_m(const LoopDetectorOptions& o, double travelled_m);
/// Whether a loop's `correction` (the measured relative pose against tracking's) is plausible
/// drift: within max_correction_m() and max_rotation_correction_rad. NaN is refused.
bool correction_plausible(const LoopDetectorOptions& o, const Eigen::Isometry3d& correction, double travelled_m);

/// How many of `points` (m) lie further than `off_plane_distance_m` from the plane that holds
/// most of them (3-point RANSAC with `plane_threshold_m`, deterministic): the off-plane rule of
/// relocalization (LoopDetectorOptions::relocalization_min_off_plane_inliers), for a pipeline's
/// own relocalizer.
int count_off_plane_points(const std::vector<Eigen::Vector3d>& points, double plane_threshold_m,
                           double off_plane_distance_m);

}  // namespace slam::loop
