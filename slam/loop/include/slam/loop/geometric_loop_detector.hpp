#pragma once
/// @file
/// Loops from depth geometry alone (docs/loop.md, "Depth-geometry loops"), for places where ORB
/// place recognition has nothing to go on (bare floors and walls): the candidates are the older
/// keyframes whose corrected camera lies within the plausible drift of the query's (the
/// LoopDetector's bound: floor + fraction of the path between them, capped) and looks the same
/// way; each is verified by point-to-plane ICP between the two keyframes' depth clouds from
/// tracking's relative pose, and accepted only with enough inliers, a low residual, a
/// well-conditioned constraint (no direction the geometry leaves free: a floor alone, one wall,
/// a corridor) and a correction within the same drift bound. Where the depth cannot fix the
/// pose (a view of the floor alone) and both keyframes have a FloorPatch, the floor's texture
/// is aligned instead (floor_texture.hpp, docs/loop.md "Floor-texture loops"): accepted with
/// align_floor_patches()'s rules and the same drift bound. The loop is a LoopCandidate of
/// geometry kDepthIcp or kFloorTexture, for the same pose-graph path as a verified ORB loop.
///
/// Threads: one owner (the loop thread); not synchronized.

#include <Eigen/Geometry>
#include <cstddef>
#include <memory>
#include <optional>
#include <vector>

#include "api/time.hpp"
#include "slam/loop/depth_icp.hpp"
#include "slam/loop/floor_texture.hpp"
#include "slam/loop/loop_detector.hpp"
#include "slam/map/map.hpp"

namespace slam::loop {

struct GeometricLoopOptions {
  DepthCloudOptions cloud;
  IcpOptions icp;
  /// The floor-texture cue (needs the keyframes' colour images and the camera's mounting).
  FloorPatchOptions floor_patch;
  FloorAlignOptions floor_align;
  /// The optical axes of query and candidate within this angle (rad): overlapping views.
  /// (default: 0.5 rad)
  double max_view_angle_rad = 0.5;
  /// The nearest candidates (camera distance) verified per keyframe at most. (default: 3)
  std::size_t max_candidates = 3;
  /// A keyframe whose own cloud has a structure eigenvalue (DepthCloud::structure_eigenvalue)
  /// under this fraction of min_eigenvalue is neither stored nor queried: no ICP against it can
  /// be well conditioned (a view of the floor alone). (default: 0.5)
  double min_structure_fraction = 0.5;
  /// Acceptance. (default: 800 inliers, 40% of the query's samples, RMS 1 cm, eigenvalue 0.01)
  int min_inliers = 800;
  double min_inlier_fraction = 0.4;
  double max_rmse_m = 0.01;
  /// The smallest eigenvalue of the ICP's scaled Hessian per inlier (IcpResult::min_eigenvalue;
  /// about the fraction of the points on the least represented of the surfaces that fix the
  /// pose): ~0 along a direction the views do not fix. On the simulator's sparse style (depth
  /// noise 2 mm at 1 m): floor only 0.0005, floor and one plain wall 0.001, a room's corner
  /// 0.039, two cabinets ahead 0.046 (tests/slam/loop/depth_icp_test.cpp).
  double min_eigenvalue = 0.01;
  /// After an accepted loop, this many keyframes go by before the next one. (default: 3)
  int keyframes_between_loops = 3;
};

/// Why the last process() gave no loop.
enum class GeometricRejection {
  kNone,           ///< a loop was accepted
  kNoCloud,        ///< the keyframe has neither a depth cloud with structure nor a floor patch
  kNoCandidate,    ///< no stored keyframe near enough, old enough and looking the same way
  kIcp,            ///< ICP did not converge, too few inliers, or the residual too high
  kDegenerate,     ///< converged, but a direction is unconstrained (and no floor patches to fix it)
  kFloorMismatch,  ///< the depth fixes no pose (floor only), and the floor patches did not align
  kImplausible,    ///< well conditioned, but the correction is beyond plausible drift
  // (in the order of how far a candidate got: last_rejection() reports the furthest)
};

/// What the last process() did (for statistics).
struct GeometricLoopReport {
  GeometricRejection rejection = GeometricRejection::kNoCloud;
  std::size_t candidates = 0;     ///< verified by ICP
  double best_eigenvalue = 0.0;   ///< the largest IcpResult::min_eigenvalue among them
  std::size_t floor_alignments = 0;  ///< floor patches aligned
  double best_floor_correlation = 0.0;  ///< the largest FloorAlignment::correlation among them
};

class GeometricLoopDetector {
 public:
  /// `drift`: the ORB detector's options, whose drift bound (max_correction_floor_m, _fraction,
  /// _cap_m, max_rotation_correction_rad) and near-in-time rules (database.min_id_gap,
  /// min_time_gap_s) apply here as well. `T_body_camera`: the camera's mounting, whose body
  /// frame has the floor as its z = 0 plane (the floor patches' frame). Throws
  /// std::invalid_argument for options out of range.
  GeometricLoopDetector(const LoopDetectorOptions& drift, const GeometricLoopOptions& options = {},
                        const Eigen::Isometry3d& T_body_camera = Eigen::Isometry3d::Identity());

  /// Queries with the keyframe (id increasing, T_world_camera corrected), then keeps its cloud
  /// when it has structure and its floor patch when it has one of a floor that does not repeat
  /// itself (FloorPatch::self_similarity; either may be null). Throws
  /// std::invalid_argument for an id not above the previous one.
  std::optional<LoopCandidate> process(map::Id id, api::Time t, const Eigen::Isometry3d& T_world_camera,
                                       std::shared_ptr<const DepthCloud> cloud,
                                       std::shared_ptr<const FloorPatch> floor = nullptr);
  /// Keeps a keyframe without querying (a loop was found otherwise); it also counts as a loop
  /// for keyframes_between_loops when `loop` is set.
  void insert(map::Id id, api::Time t, const Eigen::Isometry3d& T_world_camera,
              std::shared_ptr<const DepthCloud> cloud, std::shared_ptr<const FloorPatch> floor, bool loop = false);
  /// Moves a stored keyframe (the pose graph corrected it); unknown ids are ignored.
  void set_pose(map::Id id, const Eigen::Isometry3d& T_world_camera);

  const GeometricLoopReport& last_report() const { return report_; }
  /// Clouds kept, floor patches kept, and the memory of both (bytes).
  std::size_t stored() const;
  std::size_t stored_floor_patches() const;
  std::size_t stored_bytes() const;
  const GeometricLoopOptions& options() const { return options_; }

 private:
  struct Stored {
    map::Id id = map::kNoId;
    api::Time t;
    Eigen::Isometry3d T_world_camera = Eigen::Isometry3d::Identity();
    double path_m = 0.0;
    std::shared_ptr<const DepthCloud> cloud;  // null: no structure
    std::shared_ptr<const FloorPatch> floor;  // null: none
  };
  void add(map::Id id, api::Time t, const Eigen::Isometry3d& T_world_camera, std::shared_ptr<const DepthCloud> cloud,
           std::shared_ptr<const FloorPatch> floor);
  bool has_structure(const DepthCloud* cloud) const;
  bool usable_floor(const FloorPatch* floor) const;

  LoopDetectorOptions drift_;
  GeometricLoopOptions options_;
  Eigen::Isometry3d T_body_camera_, T_camera_body_;
  std::vector<Stored> keyframes_;
  GeometricLoopReport report_;
  int keyframes_since_loop_ = 1 << 20;
};

}  // namespace slam::loop
