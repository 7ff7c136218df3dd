// The v4l2 source: a camera plugged into robotd's computer, read through OpenCV's V4L2 backend
// (cv::VideoCapture with cv::CAP_V4L2). Color from one node; RealSense depth from its Z16 node
// where the kernel exposes it (uvcvideo), read raw (CAP_PROP_CONVERT_RGB off) as 16-bit. One
// capture thread per node; V4L2 stamps buffers on CLOCK_MONOTONIC, robotd's clock, so the clock
// mapping only guards against bad stamps. Intrinsics come from the calibration file.

#include <atomic>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <opencv2/videoio.hpp>
#include <stdexcept>
#include <thread>

#include "input_core.hpp"
#include "server/live/source.hpp"

namespace server::live {

namespace {

// One copy of a captured Mat into an api::Image (OpenCV reuses its capture buffer).
api::Image to_image(const cv::Mat& m, api::PixelFormat format, double depth_scale) {
  api::Image img;
  img.width = m.cols;
  img.height = m.rows;
  img.format = format;
  img.depth_scale = depth_scale;
  img.step = static_cast<std::size_t>(m.cols) * static_cast<std::size_t>(api::bytes_per_pixel(format));
  auto data = std::make_shared<std::vector<std::uint8_t>>(img.step * static_cast<std::size_t>(m.rows));
  for (int r = 0; r < m.rows; ++r) std::memcpy(data->data() + static_cast<std::size_t>(r) * img.step, m.ptr(r), img.step);
  img.data = std::move(data);
  return img;
}

class V4l2Source final : public Source {
 public:
  V4l2Source(V4l2SourceOptions o, SampleSink sink, Clock clock)
      : o_(std::move(o)),
        sink_(std::move(sink)),
        core_(o_.stream_timeout_s, ClockMapperOptions{}, FramePairerOptions{o_.pair_tolerance_s, 4, !o_.depth_device.empty()},
              sink_, std::move(clock)) {
    if (o_.color_device.empty()) throw std::invalid_argument("v4l2 source: the color device cannot be empty");
    if (o_.width != o_.intrinsics.width || o_.height != o_.intrinsics.height)
      throw std::invalid_argument("v4l2 source: the requested size " + std::to_string(o_.width) + "x" +
                                  std::to_string(o_.height) + " is not the calibration's " +
                                  std::to_string(o_.intrinsics.width) + "x" + std::to_string(o_.intrinsics.height));
    if (!o_.depth_device.empty() && !o_.depth_registered)
      throw std::invalid_argument("v4l2 source: depth from " + o_.depth_device +
                                  " would be used as registered to color, which it is not said to be "
                                  "(depth_registered; docs/hardware.md)");
    core_.health().expect(Stream::kColor);
    if (!o_.depth_device.empty()) core_.health().expect(Stream::kDepth);
  }
  ~V4l2Source() override { stop(); }

  std::string start() override {
    if (running_) return "";
    std::string why = open(o_.color_device, false, color_);
    if (why.empty() && !o_.depth_device.empty()) why = open(o_.depth_device, true, depth_);
    if (!why.empty()) {
      color_.release();
      depth_.release();
      return "v4l2 source: " + why + " (docs/hardware.md: v4l2-ctl --list-devices)";
    }
    if (sink_.intrinsics) sink_.intrinsics(o_.intrinsics);
    stop_ = false;
    running_ = true;
    color_thread_ = std::thread([this] { capture(color_, false); });
    if (depth_.isOpened()) depth_thread_ = std::thread([this] { capture(depth_, true); });
    return "";
  }

  void stop() override {
    stop_ = true;
    for (std::thread* t : {&color_thread_, &depth_thread_})
      if (t->joinable()) t->join();
    color_.release();
    depth_.release();
    running_ = false;
  }

  HealthSnapshot health() const override { return core_.snapshot(); }
  const char* type() const override { return "v4l2"; }

 private:
  std::string open(const std::string& device, bool depth, cv::VideoCapture& cap) const {
    if (!std::filesystem::exists(device)) return device + " does not exist";
    if (!cap.open(device, cv::CAP_V4L2)) return "cannot open " + device + " with V4L2 (busy, or not a capture node)";
    if (depth) {
      cap.set(cv::CAP_PROP_FOURCC, cv::VideoWriter::fourcc('Z', '1', '6', ' '));
      cap.set(cv::CAP_PROP_CONVERT_RGB, 0);
    }
    cap.set(cv::CAP_PROP_FRAME_WIDTH, o_.width);
    cap.set(cv::CAP_PROP_FRAME_HEIGHT, o_.height);
    cap.set(cv::CAP_PROP_FPS, o_.fps);
    const int w = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH));
    const int h = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT));
    if (w != o_.width || h != o_.height)
      return device + " gives " + std::to_string(w) + "x" + std::to_string(h) + ", not the requested " +
             std::to_string(o_.width) + "x" + std::to_string(o_.height);
    return "";
  }

  void capture(cv::VideoCapture& cap, bool depth) {
    const Stream s = depth ? Stream::kDepth : Stream::kColor;
    cv::Mat m;
    while (!stop_.load()) {
      if (!cap.read(m) || m.empty()) {  // a timeout or an unplugged camera: the health shows it
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
      const api::Time arrival = core_.now();
      core_.health().received(s, arrival);
      // V4L2's buffer stamp (CLOCK_MONOTONIC, ms); 0 when the driver gives none.
      const double ms = cap.get(cv::CAP_PROP_POS_MSEC);
      const api::Time stamp = ms > 0.0 ? api::Time::from_ns(static_cast<std::int64_t>(ms * 1e6)) : arrival;
      std::optional<api::Image> img;
      if (m.cols != o_.width || m.rows != o_.height) {
        core_.health().count(s, Reason::kSize);
        continue;
      }
      if (depth && m.type() == CV_16UC1) img = to_image(m, api::PixelFormat::kDepthU16, o_.depth_scale);
      else if (!depth && m.type() == CV_8UC3) img = to_image(m, api::PixelFormat::kBgr8, 0.0);
      else if (!depth && m.type() == CV_8UC1) img = to_image(m, api::PixelFormat::kMono8, 0.0);
      if (!img) {
        core_.health().count(s, Reason::kEncoding);
        continue;
      }
      const auto admitted = core_.admit(s, stamp, arrival);
      if (admitted) core_.image(!depth, *admitted, std::move(*img));
    }
  }

  const V4l2SourceOptions o_;
  const SampleSink sink_;
  InputCore core_;
  cv::VideoCapture color_, depth_;
  std::atomic<bool> stop_{false};
  bool running_ = false;
  std::thread color_thread_, depth_thread_;
};

}  // namespace

std::unique_ptr<Source> create_v4l2_source(V4l2SourceOptions options, SampleSink sink, Clock clock) {
  return std::make_unique<V4l2Source>(std::move(options), std::move(sink), std::move(clock));
}

}  // namespace server::live
