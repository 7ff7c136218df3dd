#pragma once
/// @file
/// Records a dataset folder in this project's TUM extension (docs/dataset-format.md), sample by
/// sample, so the simulator can save what it produces and DatasetPlayer can replay it.

#include <filesystem>
#include <memory>

#include "api/calibration.hpp"
#include "api/samples.hpp"

namespace slam::io {

/// Options of DatasetWriter.
struct DatasetWriterOptions {
  /// Replace an existing folder at finish(). (default: false, the constructor throws when the
  /// folder exists)
  bool overwrite = false;
  /// Threads that encode the PNG images while the caller goes on (0: encode in add() itself).
  /// The bytes written do not depend on it. (default: 2)
  int image_threads = 2;
};

/// Writes a dataset folder incrementally. Everything goes to "<dir>.incomplete/", which holds a
/// ".incomplete" marker file, and finish() removes the marker and renames the folder to <dir>, so
/// a crash or an exception never leaves anything that looks like a complete dataset (readers refuse
/// a folder with the marker). Output is deterministic: the same calls give the same bytes.
///
/// Files: calibration.json (at construction); rgb.txt + rgb/<t>.png and depth.txt +
/// depth/<t>.png per frame; imu.txt; wheels.txt (in encoder ticks when the calibration sets
/// encoder_ticks_per_rev, else radians); slip.txt; groundtruth.txt (T_world_camera) and
/// groundtruth_body.txt (T_world_body). A file appears only once its first line is added.
/// Stamps are written with 9 decimals, values in the shortest form that reads back exactly.
class DatasetWriter {
 public:
  /// Creates <dir>.incomplete (removing a stale one that carries the marker). Throws DatasetError
  /// when <dir> exists and options.overwrite is false, or when the folder cannot be created.
  DatasetWriter(std::filesystem::path dir, const api::Calibration& calibration,
                DatasetWriterOptions options = {});
  /// Without finish(), leaves <dir>.incomplete as it is (with its marker).
  ~DatasetWriter();
  DatasetWriter(const DatasetWriter&) = delete;
  DatasetWriter& operator=(const DatasetWriter&) = delete;

  /// Writes the frame's color (kBgr8, kRgb8 or kMono8, as PNG) and depth (kDepthU16 at the
  /// calibration's depth_scale, or kDepthF32 converted to it), whichever is not empty, at
  /// frame.t. Throws DatasetError when frame.t is not after the previous frame's. The images are
  /// encoded in the background (see image_threads); an encoding error is thrown by a later add()
  /// or by finish().
  void add(const api::ImageFrame& frame);
  /// Appends to imu.txt; stamps must increase.
  void add(const api::ImuSample& sample);
  /// Appends to wheels.txt; stamps must increase.
  void add(const api::WheelSample& sample);
  /// Appends to slip.txt.
  void add(const api::SlipInterval& interval);
  /// Appends the body pose to groundtruth_body.txt and the camera pose T_world_camera =
  /// T_world_body * T_body_camera to groundtruth.txt; stamps must increase.
  void add_ground_truth(const api::StampedPose& T_world_body);

  /// Closes the files and moves the folder to <dir>. Throws DatasetError on failure (the
  /// folder then stays incomplete). No add() after finish().
  void finish();

  /// Where the files are being written now: <dir>.incomplete before finish(), <dir> after.
  const std::filesystem::path& current_dir() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace slam::io
