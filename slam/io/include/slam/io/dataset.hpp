#pragma once
/// @file
/// A dataset folder, TUM RGB-D (with this project's extension) or EuRoC/ASL, found on disk and
/// replayed as one time-ordered stream of samples. Formats: docs/dataset-format.md.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "slam/io/text_table.hpp"
#include "slam/io/trajectory.hpp"

namespace slam::io {

enum class DatasetLayout : std::uint8_t {
  kTum,    ///< rgb.txt, depth.txt, ... in the folder (TUM RGB-D and this project's extension)
  kEuroc,  ///< mav0/cam0/data.csv, mav0/imu0/data.csv, ... (EuRoC MAV / ASL)
};

/// The files of a dataset folder; each optional is set when that file exists.
struct DatasetFiles {
  DatasetLayout layout = DatasetLayout::kTum;
  std::filesystem::path root;            ///< the folder given
  StampUnit unit = StampUnit::kSeconds;  ///< how the sensor files write stamps

  std::optional<std::filesystem::path> color_index;  ///< rgb.txt | mav0/cam0/data.csv
  std::filesystem::path color_dir;  ///< folder the color_index names are relative to
  std::optional<std::filesystem::path> depth_index;    ///< depth.txt (names relative to root)
  std::optional<std::filesystem::path> cam1_index;     ///< EuRoC mav0/cam1/data.csv
  std::filesystem::path cam1_dir;                      ///< EuRoC mav0/cam1/data
  std::optional<std::filesystem::path> imu;            ///< imu.txt | mav0/imu0/data.csv
  std::optional<std::filesystem::path> wheels;         ///< wheels.txt
  std::optional<std::filesystem::path> accelerometer;  ///< TUM accelerometer.txt
  std::optional<std::filesystem::path> slip;           ///< slip.txt
  /// calibration.json (TUM layout) | the mav0 folder holding the sensor.yaml files (EuRoC).
  std::optional<std::filesystem::path> calibration;
  /// groundtruth.txt in the TUM layout: T_world_camera (TUM convention).
  std::optional<std::filesystem::path> ground_truth_camera;
  /// groundtruth_body.txt (TUM layout), or for EuRoC groundtruth.txt at the root (TUM format) or
  /// else mav0/state_groundtruth_estimate0/data.csv: T_world_body.
  std::optional<std::filesystem::path> ground_truth_body;
};

/// Finds the files of the dataset in `root`: EuRoC when root/mav0/cam0/data.csv (or
/// root/cam0/data.csv, root being mav0) exists, else TUM. Throws DatasetError when root is not a
/// folder, holds neither layout's sensor files, or is a DatasetWriter folder that was never
/// finished (it holds the ".incomplete" marker).
DatasetFiles find_dataset_files(const std::filesystem::path& root);

/// Which frame a ground-truth trajectory gives the pose of.
enum class GroundTruthFrame : std::uint8_t {
  kCamera,  ///< poses are T_world_camera
  kBody,    ///< poses are T_world_body
};

/// A ground-truth trajectory as read from the dataset.
struct GroundTruth {
  GroundTruthFrame frame = GroundTruthFrame::kCamera;
  std::filesystem::path path;
  std::vector<api::StampedPose> poses;  ///< sorted by stamp, repeated stamps merged
  TrajectoryReadReport report;
};

/// One sample of a replay.
using Sample = std::variant<api::ImageFrame, api::ImuSample, api::WheelSample>;

/// The stamp of any sample.
api::Time sample_time(const Sample& sample);

/// Options of DatasetPlayer.
struct PlayerOptions {
  /// Color-depth association window (s). (default: 0.02, as the TUM tools)
  double max_association_difference_s = 0.02;
  /// TUM camera ("fr1", "freiburg2", "ros_default", ...) whose published intrinsics to use when
  /// the folder has no calibration.json. (default: empty, infer it from the folder name)
  std::string tum_camera;
  /// true: skip image rows whose file is missing, counted in the report; false: DatasetError
  /// naming the index file, line and image when such a row is reached. (default: false)
  bool skip_missing_images = false;
  /// false: frames come with their stamps only (empty images), for pipelines that do not look at
  /// the camera; nothing is decoded. (default: true)
  bool decode_images = true;
};

/// What the replay took in stride so far, for the caller to log.
struct PlayerReport {
  /// One per stream read: color and depth indexes (or cam0), imu, wheels.
  std::vector<StreamReport> streams;
  std::size_t unmatched_color = 0;  ///< color images with no depth within the window (TUM)
  std::size_t unmatched_depth = 0;  ///< depth images with no color within the window (TUM)
  /// Things worth a line in the log: calibration fallbacks, images listed but absent in cam1...
  std::vector<std::string> warnings;
};

/// Replays a dataset folder as one stream of samples in time order, reading each sensor file line
/// by line as it goes (nothing is loaded up front) and decoding an image only when it is returned.
///
/// TUM layout: frames are rgb.txt and depth.txt associated as the TUM tools do (frame stamp = the
/// color stamp); with only one of the two, frames carry only that image. Samples with equal stamps
/// come IMU first, then wheels, then the image. Stamps are returned as in the files (no time
/// offset applied). TUM accelerometer.txt and EuRoC cam1 are not replayed.
class DatasetPlayer {
 public:
  /// Opens the dataset in `root` (see find_dataset_files). Throws DatasetError when it has no
  /// camera, IMU or wheel stream, when calibration.json or sensor.yaml is invalid, or when both
  /// rgb.txt and depth.txt exist and no color-depth pair lies within the window.
  explicit DatasetPlayer(const std::filesystem::path& root, PlayerOptions options = {});
  ~DatasetPlayer();
  DatasetPlayer(DatasetPlayer&&) noexcept;
  DatasetPlayer& operator=(DatasetPlayer&&) noexcept;
  DatasetPlayer(const DatasetPlayer&) = delete;
  DatasetPlayer& operator=(const DatasetPlayer&) = delete;

  /// The next sample in time order; nullopt at the end. Throws DatasetError (file:line) on bad
  /// input met on the way: a malformed line, a stamp going back in time, an unreadable image.
  std::optional<Sample> next();

  const DatasetFiles& files() const;
  /// True when calibration() has something to return.
  bool has_calibration() const;
  /// calibration.json; else (TUM layout) the published intrinsics named by tum_camera or the
  /// folder name with every other field at its default; EuRoC: the sensor.yaml files.
  /// Throws DatasetError when there is none of these.
  const api::Calibration& calibration() const;
  /// The ground truth in `frame`, read from disk on each call; nullopt when the dataset has none
  /// in that frame (no conversion between frames is made).
  std::optional<GroundTruth> ground_truth(GroundTruthFrame frame) const;
  /// slip.txt's intervals, read on each call; empty when there is no slip.txt.
  std::vector<api::SlipInterval> slip_intervals() const;
  PlayerReport report() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace slam::io
