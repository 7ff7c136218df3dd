#pragma once
/// @file
/// Readers and line formatters of the sensor stream files: imu.txt, wheels.txt, the image index
/// files (rgb.txt, depth.txt, EuRoC cam0/data.csv), TUM accelerometer.txt and slip.txt. Every
/// reader streams its file line by line and follows StampedTable's stamp rules.
/// Formats: docs/dataset-format.md.

#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "api/samples.hpp"
#include "slam/io/text_table.hpp"

namespace slam::io {

/// Reads imu.txt ("t gx gy gz ax ay az": rad/s, m/s^2, IMU frame) or EuRoC imu0/data.csv (the
/// same columns with nanosecond stamps).
class ImuReader {
 public:
  /// Throws DatasetError when the file cannot be opened.
  explicit ImuReader(std::filesystem::path path, StampUnit unit = StampUnit::kSeconds);
  /// The next sample; nullopt at end of file. Throws DatasetError (file:line) on a bad row.
  std::optional<api::ImuSample> next();
  const StreamReport& report() const { return table_.report(); }

 private:
  StampedTable table_;
};

/// Options of WheelReader.
struct WheelReaderOptions {
  /// Set when wheels.txt holds accumulated encoder ticks (integers) instead of radians; the ticks
  /// are converted to radians as ticks * 2 pi / encoder_ticks_per_rev. (default: unset, radians)
  std::optional<double> encoder_ticks_per_rev;
};

/// Reads wheels.txt: "t left right", accumulated wheel angles (rad) or encoder ticks.
class WheelReader {
 public:
  /// Throws DatasetError when the file cannot be opened or ticks_per_rev is not > 0.
  explicit WheelReader(std::filesystem::path path, WheelReaderOptions options = {});
  /// The next sample, always in radians; nullopt at end of file. With ticks, a non-integer value
  /// throws DatasetError (it would be radians read as ticks).
  std::optional<api::WheelSample> next();
  const StreamReport& report() const { return table_.report(); }

 private:
  StampedTable table_;
  WheelReaderOptions options_;
};

/// One row of an image index: the stamp and the image file it names.
struct ImageEntry {
  api::Time t;
  std::filesystem::path file;  ///< image_dir / the name in the index file
};

/// Options of ImageListReader.
struct ImageListOptions {
  StampUnit unit = StampUnit::kSeconds;  ///< kNanoseconds for EuRoC data.csv
  /// What to do with a row whose image file does not exist: false (default) throws DatasetError
  /// naming the index file, line and image; true skips the row and counts it in missing_files.
  bool skip_missing_files = false;
};

/// Reads an image index: "t filename" rows (TUM rgb.txt / depth.txt, names relative to the
/// dataset folder; EuRoC cam0/data.csv, names relative to cam0/data). Images are not decoded here.
class ImageListReader {
 public:
  /// Throws DatasetError when the index cannot be opened.
  ImageListReader(std::filesystem::path index, std::filesystem::path image_dir,
                  ImageListOptions options = {});
  std::optional<ImageEntry> next();
  StreamReport report() const;

 private:
  StampedTable table_;
  std::filesystem::path image_dir_;
  ImageListOptions options_;
  std::size_t missing_ = 0;
};

/// One reading of the TUM (Kinect) accelerometer.txt: "t ax ay az" in m/s^2, no gyroscope.
struct AccelerometerSample {
  api::Time t;
  Eigen::Vector3d accel_mps2 = Eigen::Vector3d::Zero();
};

/// Reads TUM accelerometer.txt.
class AccelerometerReader {
 public:
  explicit AccelerometerReader(std::filesystem::path path);
  std::optional<AccelerometerSample> next();
  const StreamReport& report() const { return table_.report(); }

 private:
  StampedTable table_;
};

/// Reads slip.txt: "t_start t_end wheel" per line, wheel = left | right | both, t_end >= t_start.
/// Returned sorted by t_start. Throws DatasetError (file:line) on a bad line.
std::vector<api::SlipInterval> read_slip_intervals(const std::filesystem::path& path);

/// Name of a slip wheel as slip.txt writes it: "left", "right" or "both".
std::string to_string(api::SlipInterval::Wheel wheel);

/// Column header comment lines the writers put first in each file.
inline constexpr const char* kImuHeader = "# timestamp gx gy gz ax ay az";
inline constexpr const char* kWheelHeader = "# timestamp left right";
inline constexpr const char* kSlipHeader = "# t_start t_end wheel";
inline constexpr const char* kImageIndexHeader = "# timestamp filename";

/// The imu.txt line of a sample (no newline): stamp with 9 decimals, values in the shortest form
/// that reads back exactly. Throws DatasetError for non-finite values.
std::string format_imu_line(const api::ImuSample& sample);
/// The wheels.txt line of a sample in radians, or, with encoder_ticks_per_rev, in ticks rounded
/// to the nearest integer.
std::string format_wheel_line(const api::WheelSample& sample,
                              std::optional<double> encoder_ticks_per_rev = std::nullopt);
/// The slip.txt line of an interval.
std::string format_slip_line(const api::SlipInterval& interval);
/// An image index line: "t name" with `name` as given (e.g. "rgb/1.000000000.png").
std::string format_image_index_line(api::Time t, const std::string& name);

}  // namespace slam::io
