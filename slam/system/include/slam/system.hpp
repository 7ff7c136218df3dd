#pragma once
/// @file
/// The one header callers of the engine include: options, and the factory that builds the
/// pipeline they name. The interface itself (slam::System, slam::Estimate) is in
/// slam/core/system.hpp.

#include <memory>
#include <string>

#include "api/calibration.hpp"
#include "slam/core/system.hpp"

namespace slam {

struct SystemOptions {
  /// "omff" (RGB-D points/lines/planes/Manhattan), "ims" (camera + IMU + wheels with slip
  /// factor), "odometry" (wheels + gyro), "wheels" (wheels alone). (default: "odometry")
  std::string pipeline = "odometry";
  /// OMFF only: "points", "points,lines", "points,lines,planes" or "all" (= points, lines,
  /// planes and the Manhattan frame). (default: "all")
  std::string features = "all";
  /// IMS only: weight of the encoder factor: "slip" (phi_k, the paper), "fixed" (phi_k = 1),
  /// "off" (visual-inertial only). (default: "slip")
  std::string encoder_weight = "slip";
  /// OMFF only: predict with the wheel odometry and let it carry the directions the camera leaves
  /// free; false: the camera alone (wheel and IMU samples are ignored). (default: true)
  bool wheel_prior = true;
  /// IMS only: a start from rest is on a level floor (the tilt from the body, the rest of the
  /// specific force the accelerometer bias; docs/ims.md "Level start"); false: the tilt from the
  /// specific force alone (a robot parked on a slope). (default: true)
  bool level_start = true;
  /// OMFF and IMS: loop closure (slam/loop): revisits detected from keyframes, the drift
  /// corrected by the 4-DoF pose graph, lost tracking relocalized in the whole run.
  /// (default: true)
  bool loop = true;
  /// OMFF and IMS, with loop closure: depth-geometry loops too (ICP of keyframe depth clouds
  /// where ORB finds no loop; docs/loop.md "Depth-geometry loops"). (default: true)
  bool geometric_loops = true;
  /// With geometric_loops: floor-texture loops too (bird's-eye patches of the floor aligned
  /// where the depth sees the floor alone; docs/loop.md "Floor-texture loops"). (default: true)
  bool floor_loops = true;
  /// OMFF and IMS: a map file written by System::save_map() to localize in; empty: none.
  /// (default: none)
  std::string load_map;
  /// Run the background stages (local mapping, sliding window) in step with the frames instead
  /// of on their own threads, so that runs are repeatable (tests). (default: false)
  bool synchronous = false;
  /// Odometry pipelines: keep every pose (tools) or only the latest (daemon). (default: true)
  bool keep_trajectory = true;
};

/// Builds the named pipeline; throws std::invalid_argument naming the choices for an unknown
/// pipeline, feature set or encoder weight, std::runtime_error for a map file that cannot be
/// loaded (or the vocabulary).
std::unique_ptr<System> create_system(const SystemOptions& options,
                                      const api::Calibration& calibration,
                                      EstimateCallback on_estimate);

}  // namespace slam
