#pragma once
/// @file
/// IMS-VSLAM (paper section 3.2): camera + IMU + wheel encoders in a sliding window, the encoder
/// factor weighted by the slip factor phi_k. Built through slam::create_system (pipeline "ims");
/// this header is for the facade and for tests. See docs/ims.md.

#include <memory>
#include <string>

#include "api/calibration.hpp"
#include "slam/core/system.hpp"

namespace slam::vio {

struct ImsOptions {
  /// Weight of the encoder factor: "slip" (phi_k, the paper), "fixed" (phi_k = 1), "off"
  /// (visual-inertial only). (default: "slip")
  std::string encoder_weight = "slip";
  /// Run the window optimization in step with the frames (repeatable) instead of on its own
  /// thread. (default: false)
  bool synchronous = false;
  /// Keyframes in the sliding window (the newest frame comes on top). (default: 10)
  int window_keyframes = 10;
  /// Frames queued for the window thread before push() blocks. (default: 3)
  int queue_capacity = 3;
  /// IMU readings are means over the interval ending at their stamp (the simulator's IMU);
  /// false: instantaneous readings (EuRoC). (default: true)
  bool imu_interval_mean = true;
  /// Reprojection noise (px). (default: 1.5)
  double pixel_sigma_px = 1.5;
  /// Encoder velocity noise per axis of the IMU frame (m/s). (default: 0.02)
  double encoder_sigma_mps = 0.02;
  /// The wheels' displacement between window frames, its noise as a fraction of the distance
  /// (EstimatorOptions::encoder_increment_fraction); 0: no increment factor. (default: 0.002)
  double encoder_increment_fraction = 2e-3;
  /// A rest at the start is on a level floor: the accelerometer bias from it, a prior with
  /// the floor's slope as sigma (EstimatorOptions::level_start_sigma_rad); 0: the tilt from the
  /// specific force alone. (default: 0.003 rad)
  double level_start_sigma_rad = 3e-3;
  /// A track whose depth went into the marginalization prior restarts at its next new
  /// observation; false: it goes on from the next window frame, as in VINS-Mono, which counts
  /// its window observations again in every later prior (EstimatorOptions). Only with the
  /// encoders: with encoder_weight "off" tracks always go on (the long tracks carry the scale
  /// there). (default: true)
  bool restart_marginalized_tracks = true;
  /// Loop closure (slam/loop, docs/loop.md): keyframes every 0.25 m or 15 degrees go to a
  /// loop-closure thread; estimates carry its drift correction. (default: false here;
  /// slam::SystemOptions turns it on)
  bool loop_closure = false;
  /// With loop_closure: depth-geometry loops as well (LoopCloserOptions::geometric_loops).
  /// (default: true)
  bool geometric_loops = true;
  /// With geometric_loops: floor-texture loops as well (LoopCloserOptions::floor_loops).
  /// (default: true)
  bool floor_loops = true;
  /// A map file (slam_run --save-map) to localize in; empty: none. Needs loop_closure.
  std::string load_map;
};

/// Throws std::invalid_argument for an unknown encoder_weight or a window below 2 keyframes.
/// The estimate callback runs on the caller's thread of push() (one Estimate per camera frame,
/// possibly during a later push(), since a frame waits until the IMU covers its stamp) and
/// during finish().
std::unique_ptr<System> create_ims_system(const ImsOptions& options, const api::Calibration& calibration,
                                          EstimateCallback on_estimate);

}  // namespace slam::vio
