#pragma once
/// @file
/// Records a scenario to a dataset folder (docs/dataset-format.md): runs the world with the path
/// follower, renders every camera frame and writes all streams through slam::io::DatasetWriter.
/// Also draws the scenario's contact sheet (RGB frame, depth frame, top-down path).

#include <cstddef>
#include <filesystem>
#include <functional>
#include <string_view>

#include "sim/render/renderer.hpp"
#include "sim/scenario.hpp"

namespace sim {

/// The simulated RGB-D camera: 640 x 480, D435i-like colour intrinsics, no distortion.
api::CameraIntrinsics default_camera_intrinsics();

struct RecordOptions {
  render::RenderOptions render;  ///< intrinsics default to default_camera_intrinsics()
  bool overwrite = false;        ///< replace an existing output folder
  bool images = true;            ///< false: IMU, wheels, ground truth only (no rendering)
  /// Called now and then with the fraction done, for a progress display.
  std::function<void(double fraction)> progress;
  RecordOptions();
};

struct RecordReport {
  std::size_t frames = 0, imu_samples = 0, wheel_samples = 0, ground_truth_poses = 0;
  std::size_t slip_intervals = 0;
  double sim_duration_s = 0.0;
  double max_tracking_error_m = 0.0;  ///< worst distance of the robot from its reference path
};

/// Records `scenario` into `out`. Throws std::invalid_argument when the path is beyond the
/// robot's limits (with the feasibility summary), slam::io::DatasetError on a write failure; the
/// folder is then left marked incomplete (see DatasetWriter).
RecordReport record_scenario(const Scenario& scenario, const std::filesystem::path& out,
                             const RecordOptions& options);

/// Records the first `seconds` of the named scenario (default ScenarioOptions) into `dir`
/// unless a finished recording is already there (DatasetWriter only names a folder `dir` once it
/// is complete): for tests that share one short recording between runs. Processes that ask for
/// the same recording at once (ctest -j) each record into a folder of their own and rename it
/// into place; the first one there wins. Returns `dir`.
std::filesystem::path record_once(std::string_view scenario, double seconds, const std::filesystem::path& dir);
/// The same for a scenario made by the caller (changed options); `dir` must name it uniquely.
std::filesystem::path record_once(const Scenario& scenario, const std::filesystem::path& dir);

/// Writes the scenario's contact sheet to `png`: the RGB and depth frames at `frame_time_s`
/// (default: the middle of the run) and the top-down map with the ground-truth path.
void write_contact_sheet(const Scenario& scenario, const std::filesystem::path& png,
                         double frame_time_s = -1.0);

}  // namespace sim
