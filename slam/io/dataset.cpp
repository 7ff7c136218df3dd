#include "slam/io/dataset.hpp"

#include <utility>

#include "slam/io/calibration_file.hpp"
#include "slam/io/euroc.hpp"
#include "slam/io/images.hpp"
#include "slam/io/sensor_files.hpp"
#include "slam/io/tum.hpp"

namespace slam::io {
namespace {

namespace fs = std::filesystem;

std::optional<fs::path> if_file(const fs::path& p) {
  return fs::is_regular_file(p) ? std::optional<fs::path>(p) : std::nullopt;
}

}  // namespace

DatasetFiles find_dataset_files(const fs::path& root) {
  if (!fs::is_directory(root)) throw DatasetError(root.string() + ": not a folder");
  if (fs::exists(root / ".incomplete")) {
    throw DatasetError(root.string() +
                       ": incomplete dataset (its writer never finished: .incomplete marker)");
  }
  DatasetFiles f;
  f.root = root;
  std::optional<fs::path> mav0;
  if (fs::is_regular_file(root / "mav0" / "cam0" / "data.csv")) {
    mav0 = root / "mav0";
  } else if (fs::is_regular_file(root / "cam0" / "data.csv")) {
    mav0 = root;
  }
  if (mav0) {
    f.layout = DatasetLayout::kEuroc;
    f.unit = StampUnit::kNanoseconds;
    f.color_index = *mav0 / "cam0" / "data.csv";
    f.color_dir = *mav0 / "cam0" / "data";
    f.cam1_index = if_file(*mav0 / "cam1" / "data.csv");
    f.cam1_dir = *mav0 / "cam1" / "data";
    f.imu = if_file(*mav0 / "imu0" / "data.csv");
    if (fs::is_regular_file(*mav0 / "cam0" / "sensor.yaml")) f.calibration = *mav0;
    f.ground_truth_body = if_file(root / "groundtruth.txt");
    if (!f.ground_truth_body) {
      f.ground_truth_body = if_file(*mav0 / "state_groundtruth_estimate0" / "data.csv");
    }
    return f;
  }
  f.layout = DatasetLayout::kTum;
  f.unit = StampUnit::kSeconds;
  f.color_index = if_file(root / "rgb.txt");
  f.color_dir = root;
  f.depth_index = if_file(root / "depth.txt");
  f.imu = if_file(root / "imu.txt");
  f.wheels = if_file(root / "wheels.txt");
  f.accelerometer = if_file(root / "accelerometer.txt");
  f.slip = if_file(root / "slip.txt");
  f.calibration = if_file(root / "calibration.json");
  f.ground_truth_camera = if_file(root / "groundtruth.txt");
  f.ground_truth_body = if_file(root / "groundtruth_body.txt");
  if (!f.color_index && !f.depth_index && !f.imu && !f.wheels) {
    throw DatasetError(root.string() +
                       ": no dataset here: none of the TUM files rgb.txt, depth.txt, imu.txt, "
                       "wheels.txt, nor EuRoC's mav0/cam0/data.csv");
  }
  return f;
}

api::Time sample_time(const Sample& sample) {
  return std::visit([](const auto& s) { return s.t; }, sample);
}

class DatasetPlayer::Impl {
 public:
  Impl(const fs::path& root, PlayerOptions options)
      : files_(find_dataset_files(root)), options_(std::move(options)) {
    load_calibration();
    open_streams();
  }

  std::optional<Sample> next() {
    // Equal stamps: IMU, then wheels, then the image (the order of the checks below).
    int pick = -1;
    api::Time t;
    const auto consider = [&](int which, api::Time candidate) {
      if (pick < 0 || candidate < t) {
        pick = which;
        t = candidate;
      }
    };
    if (imu_head_) consider(0, imu_head_->t);
    if (wheel_head_) consider(1, wheel_head_->t);
    if (frame_head_) consider(2, frame_head_->t);
    switch (pick) {
      case 0: {
        Sample s = *imu_head_;
        imu_head_ = imu_->next();
        return s;
      }
      case 1: {
        Sample s = *wheel_head_;
        wheel_head_ = wheels_->next();
        return s;
      }
      case 2: {
        Sample s = decode(*frame_head_);
        frame_head_ = next_frame();
        return s;
      }
      default:
        return std::nullopt;
    }
  }

  const DatasetFiles& files() const { return files_; }
  bool has_calibration() const { return calibration_.has_value(); }

  const api::Calibration& calibration() const {
    if (!calibration_) throw DatasetError(files_.root.string() + ": " + no_calibration_);
    return *calibration_;
  }

  std::optional<GroundTruth> ground_truth(GroundTruthFrame frame) const {
    const auto& path =
        frame == GroundTruthFrame::kCamera ? files_.ground_truth_camera : files_.ground_truth_body;
    if (!path) return std::nullopt;
    GroundTruth gt;
    gt.frame = frame;
    gt.path = *path;
    gt.poses = path->extension() == ".csv" ? read_euroc_ground_truth(*path, &gt.report)
                                           : read_tum_trajectory(*path, &gt.report);
    return gt;
  }

  std::vector<api::SlipInterval> slip_intervals() const {
    return files_.slip ? read_slip_intervals(*files_.slip) : std::vector<api::SlipInterval>{};
  }

  PlayerReport report() const {
    PlayerReport r;
    if (pairs_) {
      r.streams.push_back(pairs_->color_report());
      r.streams.push_back(pairs_->depth_report());
      r.unmatched_color = pairs_->unmatched_color();
      r.unmatched_depth = pairs_->unmatched_depth();
    }
    if (color_only_) r.streams.push_back(color_only_->report());
    if (depth_only_) r.streams.push_back(depth_only_->report());
    if (imu_) r.streams.push_back(imu_->report());
    if (wheels_) r.streams.push_back(wheels_->report());
    r.warnings = warnings_;
    return r;
  }

 private:
  // The files of one frame, decoded only when the frame is returned.
  struct FrameFiles {
    api::Time t;
    std::optional<fs::path> color;
    std::optional<fs::path> depth;
  };

  void load_calibration() {
    if (files_.layout == DatasetLayout::kEuroc) {
      if (files_.calibration) {
        calibration_ = read_euroc_calibration(*files_.calibration);
      } else {
        no_calibration_ = "no mav0/cam0/sensor.yaml";
      }
      return;
    }
    if (files_.calibration) {
      calibration_ = read_calibration_json(*files_.calibration);
      if (!options_.tum_camera.empty()) {
        warnings_.push_back("calibration.json present: PlayerOptions::tum_camera '" +
                            options_.tum_camera + "' ignored");
      }
      return;
    }
    std::string camera = options_.tum_camera;
    std::string source = "PlayerOptions::tum_camera";
    if (camera.empty()) {
      if (const auto named = tum_camera_from_folder(files_.root)) {
        camera = std::string(*named);
        source = "the folder name";
      }
    }
    if (camera.empty()) {
      no_calibration_ =
          "no calibration.json, and the folder name names no TUM camera (freiburg1/2/3); set "
          "PlayerOptions::tum_camera";
      return;
    }
    api::Calibration c;
    c.camera = tum_intrinsics(camera);
    calibration_ = c;
    warnings_.push_back("no calibration.json: published " + camera + " intrinsics (from " + source +
                        "), every other calibration field at its default");
  }

  void open_streams() {
    const ImageListOptions list{files_.unit, options_.skip_missing_images};
    if (files_.color_index && files_.depth_index) {
      pairs_.emplace(ImageListReader(*files_.color_index, files_.color_dir, list),
                     ImageListReader(*files_.depth_index, files_.root, list),
                     options_.max_association_difference_s);
    } else if (files_.color_index) {
      color_only_.emplace(*files_.color_index, files_.color_dir, list);
    } else if (files_.depth_index) {
      depth_only_.emplace(*files_.depth_index, files_.root, list);
    }
    if (files_.imu) imu_.emplace(*files_.imu, files_.unit);
    if (files_.wheels) {
      WheelReaderOptions wheel_options;
      if (calibration_) wheel_options.encoder_ticks_per_rev = calibration_->encoder_ticks_per_rev;
      wheels_.emplace(*files_.wheels, wheel_options);
    }
    if (files_.cam1_index) scan_cam1();

    frame_head_ = next_frame();
    if (pairs_ && !frame_head_) {
      const StreamReport c = pairs_->color_report();
      const StreamReport d = pairs_->depth_report();
      throw DatasetError(files_.root.string() + ": empty association: no color image of " +
                         c.path.filename().string() + " (" + std::to_string(c.samples) +
                         " rows) has a depth image of " + d.path.filename().string() + " (" +
                         std::to_string(d.samples) + " rows) within " +
                         std::to_string(options_.max_association_difference_s) + " s");
    }
    if (imu_) imu_head_ = imu_->next();
    if (wheels_) wheel_head_ = wheels_->next();
  }

  // cam1 is not replayed, but real EuRoC folders list images that are not there: say so once.
  void scan_cam1() {
    ImageListReader cam1(*files_.cam1_index, files_.cam1_dir, {StampUnit::kNanoseconds, true});
    while (cam1.next()) {
    }
    const StreamReport r = cam1.report();
    if (r.missing_files > 0) {
      warnings_.push_back(r.path.string() + ": " + std::to_string(r.missing_files) + " of " +
                          std::to_string(r.samples + r.missing_files) +
                          " listed images are missing (cam1 is not replayed)");
    }
  }

  std::optional<FrameFiles> next_frame() {
    if (pairs_) {
      auto p = pairs_->next();
      if (!p) return std::nullopt;
      return FrameFiles{p->color.t, std::move(p->color.file), std::move(p->depth.file)};
    }
    if (color_only_) {
      auto e = color_only_->next();
      if (!e) return std::nullopt;
      return FrameFiles{e->t, std::move(e->file), std::nullopt};
    }
    if (depth_only_) {
      auto e = depth_only_->next();
      if (!e) return std::nullopt;
      return FrameFiles{e->t, std::nullopt, std::move(e->file)};
    }
    return std::nullopt;
  }

  api::ImageFrame decode(const FrameFiles& f) const {
    api::ImageFrame frame;
    frame.t = f.t;
    if (!options_.decode_images) return frame;
    if (f.color) frame.color = read_color_image(*f.color);
    if (f.depth) {
      frame.depth = read_depth_png(*f.depth, calibration_ ? calibration_->depth_scale : 5000.0);
    }
    return frame;
  }

  DatasetFiles files_;
  PlayerOptions options_;
  std::optional<api::Calibration> calibration_;
  std::string no_calibration_;
  std::vector<std::string> warnings_;

  std::optional<AssociatedImageReader> pairs_;
  std::optional<ImageListReader> color_only_;
  std::optional<ImageListReader> depth_only_;
  std::optional<ImuReader> imu_;
  std::optional<WheelReader> wheels_;

  std::optional<FrameFiles> frame_head_;
  std::optional<api::ImuSample> imu_head_;
  std::optional<api::WheelSample> wheel_head_;
};

DatasetPlayer::DatasetPlayer(const fs::path& root, PlayerOptions options)
    : impl_(std::make_unique<Impl>(root, std::move(options))) {}
DatasetPlayer::~DatasetPlayer() = default;
DatasetPlayer::DatasetPlayer(DatasetPlayer&&) noexcept = default;
DatasetPlayer& DatasetPlayer::operator=(DatasetPlayer&&) noexcept = default;

std::optional<Sample> DatasetPlayer::next() { return impl_->next(); }
const DatasetFiles& DatasetPlayer::files() const { return impl_->files(); }
bool DatasetPlayer::has_calibration() const { return impl_->has_calibration(); }
const api::Calibration& DatasetPlayer::calibration() const { return impl_->calibration(); }
std::optional<GroundTruth> DatasetPlayer::ground_truth(GroundTruthFrame frame) const {
  return impl_->ground_truth(frame);
}
std::vector<api::SlipInterval> DatasetPlayer::slip_intervals() const {
  return impl_->slip_intervals();
}
PlayerReport DatasetPlayer::report() const { return impl_->report(); }

}  // namespace slam::io
