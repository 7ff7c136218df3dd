#include "slam/io/dataset_writer.hpp"

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <system_error>
#include <utility>

#include "file_util.hpp"
#include "slam/io/calibration_file.hpp"
#include "slam/io/images.hpp"
#include "slam/io/sensor_files.hpp"
#include "slam/io/text_table.hpp"
#include "slam/io/trajectory.hpp"

namespace slam::io {
namespace {

namespace fs = std::filesystem;

constexpr const char* kMarker = ".incomplete";

// One output text file, created on its first line, with its stamp order check.
class Stream {
 public:
  Stream(const char* name, const char* header) : name_(name), header_(header) {}

  void append(const fs::path& dir, std::optional<api::Time> t, const std::string& line) {
    if (t) {
      check(dir, *t);
      last_ = t;
    }
    if (!file_) file_ = std::make_unique<detail::LineFile>(dir / name_, header_);
    file_->append(line);
  }
  // The order check alone, to run before writing anything a line refers to.
  void check(const fs::path& dir, api::Time t) const {
    if (last_ && t <= *last_) {
      throw DatasetError((dir / name_).string() + ": stamp " + t.to_string() +
                         " s is not after the previous one, " + last_->to_string() + " s");
    }
  }
  void close() {
    if (file_) file_->close();
  }

 private:
  const char* name_;
  const char* header_;
  std::unique_ptr<detail::LineFile> file_;
  std::optional<api::Time> last_;
};

}  // namespace

class DatasetWriter::Impl {
 public:
  Impl(fs::path dir, const api::Calibration& calibration, DatasetWriterOptions options)
      : dir_(std::move(dir)), calibration_(calibration), options_(options) {
    dir_ = dir_.lexically_normal();
    if (dir_.filename().empty()) dir_ = dir_.parent_path();  // "out/" is "out"
    current_ = dir_.string() + ".incomplete";
    if (fs::exists(dir_) && !options_.overwrite) {
      throw DatasetError(dir_.string() + ": already exists (DatasetWriterOptions::overwrite)");
    }
    std::error_code ec;
    if (fs::exists(current_)) {
      if (!fs::exists(current_ / kMarker)) {
        throw DatasetError(current_.string() + ": exists and is not an unfinished dataset");
      }
      fs::remove_all(current_, ec);
      if (ec) fail("cannot remove the stale unfinished folder: " + ec.message());
    }
    fs::create_directories(current_, ec);
    if (ec) fail("cannot create folder: " + ec.message());
    detail::write_text_file(current_ / kMarker,
                            "written by slam::io::DatasetWriter; not finished\n");
    write_calibration_json(current_ / "calibration.json", calibration_);
  }

  void add(const api::ImageFrame& frame) {
    ensure_open();
    if (frame.color.empty() && frame.depth.empty()) {
      throw DatasetError("frame at " + frame.t.to_string() + " s has neither color nor depth");
    }
    // Both order checks first, so that a rejected frame writes nothing.
    if (!frame.color.empty()) rgb_.check(current_, frame.t);
    if (!frame.depth.empty()) depth_.check(current_, frame.t);
    const std::string name = frame.t.to_string() + ".png";
    if (!frame.color.empty()) {
      write_image("rgb", name, [&](const fs::path& p) { write_color_png(p, frame.color); });
      rgb_.append(current_, frame.t, format_image_index_line(frame.t, "rgb/" + name));
    }
    if (!frame.depth.empty()) {
      write_image("depth", name, [&](const fs::path& p) {
        write_depth_png(p, frame.depth, calibration_.depth_scale);
      });
      depth_.append(current_, frame.t, format_image_index_line(frame.t, "depth/" + name));
    }
  }

  void add(const api::ImuSample& s) {
    ensure_open();
    imu_.append(current_, s.t, format_imu_line(s));
  }

  void add(const api::WheelSample& s) {
    ensure_open();
    wheels_.append(current_, s.t, format_wheel_line(s, calibration_.encoder_ticks_per_rev));
  }

  void add(const api::SlipInterval& s) {
    ensure_open();
    if (s.t_end < s.t_start) {
      throw DatasetError("slip interval ends (" + s.t_end.to_string() + " s) before it starts (" +
                         s.t_start.to_string() + " s)");
    }
    slip_.append(current_, std::nullopt, format_slip_line(s));
  }

  void add_ground_truth(const api::StampedPose& T_world_body) {
    ensure_open();
    const Eigen::Vector4d& q = T_world_body.q_xyzw;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
    T.translation() = T_world_body.p;
    const Eigen::Isometry3d T_world_camera = T * calibration_.T_body_camera;
    const Eigen::Quaterniond qc(T_world_camera.rotation());
    api::StampedPose camera;
    camera.t = T_world_body.t;
    camera.p = T_world_camera.translation();
    camera.q_xyzw = Eigen::Vector4d(qc.x(), qc.y(), qc.z(), qc.w());
    const std::string body_line = format_tum_pose(T_world_body);
    const std::string camera_line = format_tum_pose(camera);
    gt_camera_.check(current_, camera.t);
    gt_body_.append(current_, T_world_body.t, body_line);
    gt_camera_.append(current_, camera.t, camera_line);
  }

  void finish() {
    ensure_open();
    for (Stream* s : {&rgb_, &depth_, &imu_, &wheels_, &slip_, &gt_camera_, &gt_body_}) s->close();
    std::error_code ec;
    if (fs::exists(dir_)) {
      fs::remove_all(dir_, ec);
      if (ec) fail("cannot replace " + dir_.string() + ": " + ec.message());
    }
    fs::remove(current_ / kMarker, ec);
    if (ec) fail("cannot remove the .incomplete marker: " + ec.message());
    fs::rename(current_, dir_, ec);
    if (ec) {
      detail::write_text_file(current_ / kMarker, "finish() failed\n");
      fail("cannot rename to " + dir_.string() + ": " + ec.message());
    }
    current_ = dir_;
    finished_ = true;
  }

  const fs::path& current_dir() const { return current_; }

 private:
  void ensure_open() const {
    if (finished_) throw DatasetError(dir_.string() + ": DatasetWriter already finished");
  }

  template <class Write>
  void write_image(const char* folder, const std::string& name, Write write) {
    const fs::path sub = current_ / folder;
    std::error_code ec;
    fs::create_directories(sub, ec);
    if (ec) fail("cannot create " + sub.string() + ": " + ec.message());
    write(sub / name);
  }

  [[noreturn]] void fail(const std::string& message) const {
    throw DatasetError(current_.string() + ": " + message);
  }

  fs::path dir_;
  fs::path current_;
  api::Calibration calibration_;
  DatasetWriterOptions options_;
  bool finished_ = false;
  Stream rgb_{"rgb.txt", kImageIndexHeader};
  Stream depth_{"depth.txt", kImageIndexHeader};
  Stream imu_{"imu.txt", kImuHeader};
  Stream wheels_{"wheels.txt", kWheelHeader};
  Stream slip_{"slip.txt", kSlipHeader};
  Stream gt_camera_{"groundtruth.txt", "# timestamp tx ty tz qx qy qz qw (T_world_camera)"};
  Stream gt_body_{"groundtruth_body.txt", "# timestamp tx ty tz qx qy qz qw (T_world_body)"};
};

DatasetWriter::DatasetWriter(fs::path dir, const api::Calibration& calibration,
                             DatasetWriterOptions options)
    : impl_(std::make_unique<Impl>(std::move(dir), calibration, options)) {}
DatasetWriter::~DatasetWriter() = default;
void DatasetWriter::add(const api::ImageFrame& frame) { impl_->add(frame); }
void DatasetWriter::add(const api::ImuSample& sample) { impl_->add(sample); }
void DatasetWriter::add(const api::WheelSample& sample) { impl_->add(sample); }
void DatasetWriter::add(const api::SlipInterval& interval) { impl_->add(interval); }
void DatasetWriter::add_ground_truth(const api::StampedPose& T_world_body) {
  impl_->add_ground_truth(T_world_body);
}
void DatasetWriter::finish() { impl_->finish(); }
const fs::path& DatasetWriter::current_dir() const { return impl_->current_dir(); }

}  // namespace slam::io
