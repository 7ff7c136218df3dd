#pragma once
/// @file
/// Keyframes for loop detection straight from a recorded dataset, without a pipeline: every
/// stride-th colour frame from `offset`, ORB with OMFF's default options, depth at each keypoint,
/// and the ground-truth camera pose. For the tests and benchmarks of slam_loop only: keypoints
/// are taken as undistorted (true of the simulator's camera).

#include <filesystem>
#include <functional>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "slam/loop/loop_detector.hpp"

namespace slam::loop::testing {

struct DatasetKeyFrame {
  int frame = 0;                 ///< index of the colour frame in the dataset
  LoopKeyFrame keyframe;         ///< id = the count of keyframes before it; T_world_camera = truth
  double orb_ms = 0.0;           ///< gray conversion + ORB extraction (wall, ms)
  api::Image depth;              ///< the frame's depth image (shared pixels; empty without depth)
  api::Image color;              ///< the frame's colour image (shared pixels)
};

struct DatasetKeyFrameOptions {
  int offset = 0;      ///< first frame taken (default: 0)
  int stride = 10;     ///< every stride-th frame from offset (default: 10)
  int max_frames = 0;  ///< stop before this frame index; 0: the whole dataset (default: 0)
};

/// Calls `on_keyframe` for each keyframe in order and returns the dataset's camera intrinsics.
/// Throws slam::io::DatasetError for an unreadable dataset, std::runtime_error when it has no
/// camera ground truth.
api::CameraIntrinsics for_each_dataset_keyframe(const std::filesystem::path& dir, const DatasetKeyFrameOptions& options,
                                                const std::function<void(const DatasetKeyFrame&)>& on_keyframe);

}  // namespace slam::loop::testing
