#pragma once
/// @file
/// OMFF-SLAM (paper section 3.1): ORB-SLAM2-style RGB-D tracking and local mapping with points,
/// lines, planes and the Manhattan frame, behind slam::System. See docs/omff.md.
///
/// Frames: the world frame is the camera frame of the first keyframe; estimates carry
/// T_world_camera and T_world_body = T_world_camera * T_body_camera^-1. Threads: tracking runs
/// on the caller's thread of push(); local mapping runs on its own thread unless
/// `synchronous`. Estimates come out on the push() thread.

#include <memory>
#include <string>

#include "api/calibration.hpp"
#include "slam/core/system.hpp"
#include "slam/features/lines.hpp"
#include "slam/features/matching.hpp"
#include "slam/features/orb.hpp"
#include "slam/map/map.hpp"
#include "slam/planes/manhattan.hpp"
#include "slam/planes/plane_extractor.hpp"
#include "slam/rgbd/pose_optimizer.hpp"

namespace slam::rgbd {

/// Sigmas of the wheel odometry's body motion over one frame interval: a floor plus a part that
/// grows with the distance driven and the angle turned (docs/omff.md, "Wheel prior").
struct WheelMotionNoise {
  double forward_m = 0.002, forward_per_m = 0.05;  ///< along the wheels (m, m per m driven)
  double lateral_m = 0.002, lateral_per_m = 0.02;  ///< sideways: a wheeled robot does not slide
  double vertical_m = 0.005;                       ///< the odometry is planar (m)
  double tilt_rad = 0.005;                         ///< roll and pitch: not measured (rad)
  double yaw_rad = 0.002, yaw_per_rad = 0.02;      ///< the gyro's (or the wheels') heading
};

struct OmffOptions {
  // --- feature set -------------------------------------------------------------------------
  bool use_lines = true;      ///< FLD + LBD line features (default: true)
  bool use_planes = true;     ///< AHC planes from depth (default: true)
  bool use_manhattan = true;  ///< Manhattan-frame rotation residual (default: true)
  /// The feature set by slam_run's --features name: "points", "points,lines",
  /// "points,lines,planes", "all". Throws std::invalid_argument naming the choices otherwise.
  static OmffOptions from_feature_set(const std::string& features);

  // --- extractors ----------------------------------------------------------------------------
  features::OrbOptions orb;  ///< (defaults: 1000 features, 8 levels, 1.2)
  features::LineOptions lines = default_line_options();
  planes::PlaneExtractionOptions planes;
  planes::ManhattanOptions manhattan;
  static features::LineOptions default_line_options();
  double min_depth_m = 0.2;  ///< depth outside [min, max] is missing (m) (default: 0.2, 6)
  double max_depth_m = 6.0;
  /// Points with depth up to this make map points at keyframes (m) (default: 4.5, ORB-SLAM2's
  /// "close" points: depth noise grows with z^2)
  double close_depth_m = 4.5;

  // --- measurement noise ---------------------------------------------------------------------
  /// Point reprojection sigma at octave 0 (px); octave l: times scale_factor^l. (default: 1)
  double point_sigma_px = 1.0;
  /// Depth term of points: sigma_z = factor * planes.noise.sigma_m(z) (the depth noise model).
  /// (default: 2)
  double depth_sigma_factor = 2.0;
  /// Endpoint-to-line distance sigma (px). (default: 1.5)
  double line_sigma_px = 1.5;
  /// The planes' (n, d) covariance from the extractor is floored at this sigma (rad and m),
  /// since it ignores model errors. (default: 0.01)
  double plane_min_sigma = 0.01;
  /// Manhattan rotation residual sigma per axis (rad). (default: 0.01)
  double manhattan_sigma_rad = 0.01;
  /// Constant-velocity prior on the tracked pose (m, rad per frame); it only decides the
  /// directions the observations leave free (e.g. sliding along a bare floor). (default: 0.05,
  /// 0.05)
  double prior_sigma_m = 0.05;
  double prior_sigma_rad = 0.05;
  /// Predict with the wheel odometry (yaw from the gyro when IMU samples come) instead of the
  /// constant-velocity model whenever wheel samples cover the frame interval, and hold the pose
  /// to it with wheel_noise: the directions the camera leaves free (a bare floor) then follow
  /// the wheels. (default: true; the engine runs camera-only when no wheel samples come)
  bool use_wheel_prior = true;
  WheelMotionNoise wheel_noise;
  /// A frame further than this past the newest wheel sample gets no wheel prior (s). (default:
  /// 0.1)
  double wheel_max_extrapolation_s = 0.1;

  // --- tracking ------------------------------------------------------------------------------
  /// Keyframes whose landmarks form the local map: the reference keyframe's best covisible
  /// ones. (default: 12)
  int local_keyframes = 12;
  /// Search window of the first projection pass from the predicted pose, and of the second pass
  /// from the optimized pose (level-0 px). (default: 15, 4)
  float search_radius_px = 15.0f;
  float refine_radius_px = 4.0f;
  int max_point_distance = 64;  ///< Hamming threshold for points (bits) (default: 64)
  int max_line_distance = 80;   ///< Hamming threshold for LBD lines (bits) (default: 80)
  /// Plane association: normals within this angle and offsets within this distance.
  /// (default: 10 deg, 0.1 m)
  double plane_max_angle_rad = 0.17453292519943295;
  double plane_max_offset_m = 0.10;
  /// Enough point inliers to call a frame tracked on points alone. (default: 30)
  int min_point_inliers = 30;
  /// A direction of the pose counts as constrained by the camera when the information of the
  /// inlier points, lines, planes and Manhattan frame along it (translation m^-2, rotation
  /// rad^-2) reaches this. (default: 1e3, i.e. about 3 cm / 2 deg)
  double min_constraint_information = 1e3;
  /// Without enough points, a frame is tracked when the camera constrains all six directions,
  /// or, with the wheel prior, at least this many (a bare floor: 3, its distance and the two
  /// tilts; the wheels carry the rest). The constant-velocity model never counts. (default: 3)
  int min_constrained_directions = 3;
  /// ... and only in frames with fewer keypoints than this: where points exist but fail, the
  /// frame is lost. (default: 300)
  int structure_tracking_max_keypoints = 300;
  PoseOptimizerOptions pose;  ///< rounds and chi-square thresholds of pose optimization

  // --- keyframes and local mapping -----------------------------------------------------------
  int max_frames_between_keyframes = 30;  ///< (default: 30, one second at 30 Hz)
  double keyframe_ref_ratio = 0.75;        ///< tracked < ratio * reference keyframe's (0.75)
  int local_ba_keyframes = 8;              ///< optimized keyframes (default: 8)
  int local_ba_iterations = 8;             ///< LM iterations (default: 8)
  /// New map points by triangulation between keyframes for keypoints without depth (or beyond
  /// close_depth_m), against the keyframe's best covisible ones and the two before it (the
  /// paper's Fig. 2). (default: true, 10)
  bool triangulate_points = true;
  int triangulation_keyframes = 10;
  map::CullingOptions culling;
  /// Relocalization: candidate keyframes (the newest ones) and inliers needed. (default: 30, 30)
  int relocalization_keyframes = 30;
  int relocalization_min_inliers = 30;

  // --- loop closure (slam/loop, docs/loop.md) -------------------------------------------------
  /// Keyframes go to a loop-closure thread (bag of words, verification, 4-DoF pose graph); the
  /// estimates carry its drift correction, and a lost frame is relocalized against every
  /// keyframe of the run. (default: false here; slam::SystemOptions turns it on)
  bool loop_closure = false;
  /// With loop_closure: depth-geometry loops as well (LoopCloserOptions::geometric_loops).
  /// (default: true)
  bool geometric_loops = true;
  /// With geometric_loops: floor-texture loops as well (LoopCloserOptions::floor_loops).
  /// (default: true)
  bool floor_loops = true;
  /// A map file (slam_run --save-map) to localize in; empty: none. Needs loop_closure.
  std::string load_map;

  /// Run local mapping in step with the frames (repeatable results, tests). (default: false)
  bool synchronous = false;
};

/// Builds the pipeline. Throws std::invalid_argument for an unusable calibration, and
/// std::runtime_error for a vocabulary or map file that cannot be read.
std::unique_ptr<System> create_omff_system(const OmffOptions& options, const api::Calibration& calibration,
                                           EstimateCallback on_estimate);

}  // namespace slam::rgbd
