#include "slam/io/dataset_writer.hpp"

#include <Eigen/Geometry>
#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>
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

// Runs image-encoding jobs on a few threads with a bounded queue; the first exception a job
// throws is kept and rethrown by rethrow() (on the writer's next call) or wait().
class JobPool {
 public:
  explicit JobPool(int threads) : capacity_(static_cast<std::size_t>(4 * std::max(threads, 1))) {
    for (int i = 0; i < threads; ++i) workers_.emplace_back([this] { work(); });
  }
  ~JobPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    changed_.notify_all();
    for (auto& w : workers_) w.join();
  }
  JobPool(const JobPool&) = delete;
  JobPool& operator=(const JobPool&) = delete;

  bool threaded() const { return !workers_.empty(); }

  // Queues a job, or runs it here when the pool has no threads; blocks while the queue is full.
  void submit(std::function<void()> job) {
    if (workers_.empty()) return job();
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [&] { return jobs_.size() < capacity_ || error_; });
    if (error_) return;
    jobs_.push_back(std::move(job));
    changed_.notify_all();
  }
  // Waits until every queued job has run.
  void wait() {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [&] { return jobs_.empty() && running_ == 0; });
    rethrow_locked();
  }
  void rethrow() {
    std::lock_guard<std::mutex> lock(mutex_);
    rethrow_locked();
  }

 private:
  void rethrow_locked() {
    if (error_) std::rethrow_exception(error_);
  }
  void work() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (true) {
      changed_.wait(lock, [&] { return stop_ || !jobs_.empty(); });
      if (jobs_.empty()) return;  // stopping, nothing left
      std::function<void()> job = std::move(jobs_.front());
      jobs_.pop_front();
      ++running_;
      lock.unlock();
      changed_.notify_all();
      std::exception_ptr error;
      try {
        job();
      } catch (...) {
        error = std::current_exception();
      }
      lock.lock();
      --running_;
      if (error && !error_) error_ = error;
      changed_.notify_all();
    }
  }

  std::size_t capacity_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<std::function<void()>> jobs_;
  std::size_t running_ = 0;
  std::exception_ptr error_;
  bool stop_ = false;
  std::vector<std::thread> workers_;
};

class DatasetWriter::Impl {
 public:
  Impl(fs::path dir, const api::Calibration& calibration, DatasetWriterOptions options)
      : dir_(std::move(dir)), calibration_(calibration), options_(options),
        images_(std::max(0, options.image_threads)) {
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
    images_.rethrow();
    const std::string name = frame.t.to_string() + ".png";
    // The PNGs are encoded on the pool's threads (the pixel buffers are shared, not copied);
    // the index lines are written here, in call order, so the files do not depend on timing.
    if (!frame.color.empty()) {
      const fs::path path = image_path("rgb", name);
      images_.submit([path, image = frame.color] { write_color_png(path, image); });
      rgb_.append(current_, frame.t, format_image_index_line(frame.t, "rgb/" + name));
    }
    if (!frame.depth.empty()) {
      const fs::path path = image_path("depth", name);
      images_.submit([path, image = frame.depth, scale = calibration_.depth_scale] {
        write_depth_png(path, image, scale);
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
    images_.wait();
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

  // The path of an image file, creating its folder on first use.
  fs::path image_path(const char* folder, const std::string& name) {
    const fs::path sub = current_ / folder;
    std::error_code ec;
    fs::create_directories(sub, ec);
    if (ec) fail("cannot create " + sub.string() + ": " + ec.message());
    return sub / name;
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
  JobPool images_;  // last: its threads are joined first on destruction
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
