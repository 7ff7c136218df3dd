// live_bench: the latency the ros2 source adds (issue 11, bench/RESULTS.md "Live input"). A child
// process publishes 640x480 RGB-D frames as the RealSense driver does (CameraInfo, bgr8 color,
// 16UC1 aligned depth, all with one stamp) plus IMU at 200 Hz, over loopback; this process runs
// the ros2 source and stamps each frame as it is handed to the sink, i.e. where robotd pushes it
// into the SLAM thread. Everything after that hand-over is the same for the dataset source, so
// "color write started -> frame handed over" is the latency the DDS path adds over the dataset
// path (both clocks are this host's CLOCK_MONOTONIC: the write time travels in the first pixels).
// "depth write started -> handed over" is the last image's transfer plus robotd's receive side
// (deserialization, the one copy, pairing); the publisher's dds_write time is printed too. Also
// times convert_image alone (the one copy per image).
//
//   live_bench [--frames N] [--rate-hz 30] [--best-effort | --best-effort-reader] [--dds-domain N]
//              [--config URI] [--glibc-default-allocator] [--sink-delay-ms MS]
//
// --best-effort: best-effort writers and readers; --best-effort-reader: a reliable writer with a
// best-effort reader. Both processes apply robotd's allocator setting (keep_image_memory) unless
// --glibc-default-allocator. The JSON has the receiving process's minor page faults.
// --sink-delay-ms: the sink sleeps this long per frame (a listener slower than the camera: where
// the frames it cannot take go, in the per-stream drop counts and the UDP receive-buffer errors).
//
// Prints one JSON object.

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/live/allocator.hpp"
#include "server/live/detail/sensor_publisher.hpp"
#include "server/live/image_encoding.hpp"
#include "server/live/source.hpp"

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kW = 640, kH = 480;

std::int64_t steady_ns() { return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count(); }
std::int64_t unix_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

struct Args {
  int frames = 600;
  double rate_hz = 30.0;
  bool reliable = true;         // the reader's QoS
  bool writer_reliable = true;  // the publisher's (a reliable writer also matches a best-effort reader)
  std::uint32_t domain = 0;
  std::string config = std::string("file://") + ROBOT_DDS_LOOPBACK_XML;
  bool keep_image_memory = true;  // as robotd with a live source (server/live/allocator.hpp)
  double sink_delay_ms = 0.0;     // a sink (hence the listener) this slow: where does a flood go?
};

// The non-zero rejection / drop counts of a stream, by reason.
nlohmann::json reasons(const server::live::StreamSnapshot& s) {
  nlohmann::json j = nlohmann::json::object();
  for (std::size_t r = 0; r < server::live::kReasonCount; ++r)
    if (s.by_reason[r] > 0) j[server::live::to_string(static_cast<server::live::Reason>(r))] = s.by_reason[r];
  return j;
}

nlohmann::json quantiles_ms(std::vector<double> v) {
  if (v.empty()) return nullptr;
  std::sort(v.begin(), v.end());
  const auto q = [&v](double p) {
    const auto rank = static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size())));
    return v[std::clamp<std::size_t>(rank, 1, v.size()) - 1] * 1e3;
  };
  return {{"n", v.size()}, {"p50_ms", q(0.5)}, {"p90_ms", q(0.9)}, {"p99_ms", q(0.99)}, {"max_ms", v.back() * 1e3}};
}

api::Image image(api::PixelFormat f) {
  api::Image i;
  i.width = kW;
  i.height = kH;
  i.format = f;
  i.depth_scale = 1000.0;
  i.step = static_cast<std::size_t>(kW * api::bytes_per_pixel(f));
  auto d = std::make_shared<std::vector<std::uint8_t>>(i.step * kH);
  for (std::size_t k = 0; k < d->size(); ++k) d->at(k) = static_cast<std::uint8_t>(k * 7);
  i.data = d;
  return i;
}

// The host's UDP RcvbufErrors (datagrams dropped on a full socket receive buffer), -1 if unknown.
long udp_rcvbuf_errors() {
  std::FILE* f = std::fopen("/proc/net/snmp", "r");
  if (!f) return -1;
  char line[1024];
  long v = -1;
  bool header_seen = false;
  while (std::fgets(line, sizeof line, f)) {
    if (std::strncmp(line, "Udp: ", 5) != 0) continue;
    if (!header_seen) {
      header_seen = true;
      continue;
    }
    long fields[6] = {};
    if (std::sscanf(line + 5, "%ld %ld %ld %ld %ld", &fields[0], &fields[1], &fields[2], &fields[3], &fields[4]) == 5)
      v = fields[4];  // InDatagrams NoPorts InErrors OutDatagrams RcvbufErrors
    break;
  }
  std::fclose(f);
  return v;
}

server::live::detail::SensorPublisherOptions topics(const Args& a, const std::string& ns) {
  server::live::detail::SensorPublisherOptions o;
  o.domain_id = a.domain;
  o.cyclone_config = a.config;
  o.ros_namespace = ns;
  for (std::string* t : {&o.color_topic, &o.depth_topic, &o.camera_info_topic, &o.imu_topic, &o.wheels_topic}) *t = t->substr(1);
  o.wheels_topic.clear();
  o.reliable = a.writer_reliable;
  return o;
}

int publish(const Args& a, const std::string& ns) {
  server::live::detail::SensorPublisher pub(topics(a, ns));
  if (!pub.wait_for_subscriber(10.0)) return 1;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  api::ImageFrame f;
  f.depth = image(api::PixelFormat::kDepthU16);
  api::CameraIntrinsics k;
  auto color = std::make_shared<std::vector<std::uint8_t>>(*image(api::PixelFormat::kBgr8).data);
  auto depth = std::make_shared<std::vector<std::uint8_t>>(*f.depth.data);
  std::vector<double> d_storage;
  f.color = image(api::PixelFormat::kBgr8);
  const auto period = std::chrono::nanoseconds(static_cast<std::int64_t>(1e9 / a.rate_hz));
  auto next = Clock::now();
  const std::int64_t unix0 = unix_ns(), steady0 = steady_ns();
  std::vector<double> write_s;
  for (int i = 0; i < a.frames; ++i) {
    // IMU at ~200 Hz between frames (as the D435i's united IMU).
    for (int j = 0; j < 6; ++j) {
      std::this_thread::sleep_until(next + period * j / 6);
      pub.publish_imu(api::ImuSample{}, unix0 + (steady_ns() - steady0));
    }
    next += period;
    std::this_thread::sleep_until(next);
    // As SensorPublisher::publish_frame (CameraInfo, color, depth), written out so that the depth
    // image carries the moment its own write started.
    const std::int64_t w = steady_ns();
    const std::int64_t stamp = unix0 + (w - steady0);
    std::memcpy(color->data(), &w, sizeof w);
    namespace dd = server::dds::detail;
    dd::CameraInfoMsg info;
    server::live::detail::fill_camera_info(k, stamp, "cam", d_storage, info);
    pub.write_camera_info(info);
    dd::ImageMsg cm;
    server::live::detail::fill_image(f.color, "bgr8", color->data(), color->size(), stamp, "cam", cm);
    pub.write_color(cm);
    const std::int64_t wd = steady_ns();
    std::memcpy(depth->data(), &wd, sizeof wd);
    dd::ImageMsg dm;
    server::live::detail::fill_image(f.depth, "16UC1", depth->data(), depth->size(), stamp, "cam", dm);
    pub.write_depth(dm);
    write_s.push_back(static_cast<double>(steady_ns() - w) * 1e-9);
  }
  // The publisher's own share: CameraInfo + color + depth dds_write calls (serialization, sends).
  std::fprintf(stderr, "publisher dds_write of a frame: %s\n", quantiles_ms(write_s).dump().c_str());
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  a.domain = static_cast<std::uint32_t>(20 + (::getpid() * 7 + 5) % 200);
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto value = [&] { return i + 1 < argc ? std::string(argv[++i]) : std::string(); };
    if (f == "--frames") a.frames = std::stoi(value());
    else if (f == "--rate-hz") a.rate_hz = std::stod(value());
    else if (f == "--best-effort") a.reliable = a.writer_reliable = false;
    else if (f == "--best-effort-reader") a.reliable = false;
    else if (f == "--dds-domain") a.domain = static_cast<std::uint32_t>(std::stoul(value()));
    else if (f == "--config") a.config = value();
    else if (f == "--glibc-default-allocator") a.keep_image_memory = false;
    else if (f == "--sink-delay-ms") a.sink_delay_ms = std::stod(value());
    else {
      std::fprintf(stderr, "usage: live_bench [--frames N] [--rate-hz 30] [--best-effort | --best-effort-reader] [--dds-domain N] [--config URI] [--glibc-default-allocator] [--sink-delay-ms MS]\n");
      return 2;
    }
  }
  const std::string ns = "live_bench_" + std::to_string(::getpid());

  // convert_image alone: the one copy of a 640x480 bgr8 and 16UC1 image.
  std::vector<double> convert_s;
  {
    const api::Image c = image(api::PixelFormat::kBgr8), d = image(api::PixelFormat::kDepthU16);
    std::size_t bytes = 0;
    for (int i = 0; i < 300; ++i) {
      const auto t0 = Clock::now();
      server::live::RawImage rc{kW, kH, "bgr8", false, static_cast<std::uint32_t>(c.step), c.data->data(), c.data->size()};
      server::live::RawImage rd{kW, kH, "16UC1", false, static_cast<std::uint32_t>(d.step), d.data->data(), d.data->size()};
      const auto a1 = server::live::convert_image(rc, server::live::ImageRole::kColor);
      const auto a2 = server::live::convert_image(rd, server::live::ImageRole::kDepth);
      convert_s.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
      bytes = server::live::copied_bytes(*a1.image) + server::live::copied_bytes(*a2.image);
    }
    std::fprintf(stderr, "convert: %zu bytes copied per frame (color + depth, once each)\n", bytes);
  }

  std::mutex m;
  std::vector<double> latency_s, depth_latency_s;
  server::live::SampleSink sink;
  sink.frame = [&](const api::ImageFrame& f) {
    const std::int64_t now = steady_ns();
    std::int64_t w = 0, wd = 0;
    std::memcpy(&w, f.color.data->data(), sizeof w);
    std::memcpy(&wd, f.depth.data->data(), sizeof wd);
    {
      std::lock_guard l(m);
      latency_s.push_back(static_cast<double>(now - w) * 1e-9);
      depth_latency_s.push_back(static_cast<double>(now - wd) * 1e-9);
    }
    if (a.sink_delay_ms > 0) std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(a.sink_delay_ms));
  };
  server::live::Ros2SourceOptions o;
  o.domain_id = a.domain;
  o.cyclone_config = a.config;
  o.ros_namespace = ns;
  for (std::string* t : {&o.color_topic, &o.depth_topic, &o.camera_info_topic, &o.imu_topic}) *t = t->substr(1);
  o.wheels_topic.clear();
  o.reliable = a.reliable;
  // Fork before this process touches Cyclone (a child of a process with Cyclone's threads running
  // would inherit its locks without its threads); the child waits for the reader to match.
  const pid_t child = ::fork();
  if (child == 0) _exit(publish(a, ns));
  // This process only: the publisher stands for the camera driver, another program.
  const server::live::AllocatorSetting allocator =
      a.keep_image_memory ? server::live::keep_image_memory() : server::live::AllocatorSetting{};
  std::fprintf(stderr, "%s\n", allocator.describe().c_str());
  rusage usage0{};
  getrusage(RUSAGE_SELF, &usage0);
  const long rcvbuf_errors0 = udp_rcvbuf_errors();
  auto src = server::live::create_ros2_source(o, sink, [] { return api::Time::from_ns(steady_ns()); });
  if (const std::string why = src->start(); !why.empty()) {
    std::fprintf(stderr, "%s\n", why.c_str());
    return 3;
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const server::live::HealthSnapshot h = src->health();
  src->stop();
  rusage usage1{};
  getrusage(RUSAGE_SELF, &usage1);
  const long rcvbuf_errors = udp_rcvbuf_errors() - rcvbuf_errors0;

  std::vector<double> steady, steady_depth;  // without the first second (discovery, first allocations)
  {
    std::lock_guard l(m);
    const std::size_t skip = std::min<std::size_t>(latency_s.size(), static_cast<std::size_t>(a.rate_hz));
    steady.assign(latency_s.begin() + static_cast<std::ptrdiff_t>(skip), latency_s.end());
    steady_depth.assign(depth_latency_s.begin() + static_cast<std::ptrdiff_t>(skip), depth_latency_s.end());
  }
  nlohmann::json out = {
      {"frames_published", a.frames},
      {"frames_handed_over", latency_s.size()},
      {"qos", a.reliable ? "reliable" : a.writer_reliable ? "reliable_writer_best_effort_reader" : "best_effort"},
      {"rate_hz", a.rate_hz},
      {"image", "640x480 bgr8 + 16UC1 + CameraInfo, IMU 200 Hz"},
      {"write_to_handover", quantiles_ms(steady)},
      {"depth_write_to_handover", quantiles_ms(steady_depth)},
      {"convert_color_and_depth", quantiles_ms(convert_s)},
      {"color_not_handed_over", reasons(h.streams[0])},
      {"depth_not_handed_over", reasons(h.streams[1])},
      {"allocator", allocator.describe()},
      {"color_received", h.streams[0].received},
      {"depth_received", h.streams[1].received},
      {"udp_rcvbuf_errors", rcvbuf_errors},
      {"receiver_minor_faults_per_frame",
       static_cast<double>(usage1.ru_minflt - usage0.ru_minflt) / static_cast<double>(std::max(1, a.frames))},
      {"publisher_exit", WIFEXITED(status) ? WEXITSTATUS(status) : -1},
  };
  std::printf("%s\n", out.dump().c_str());
  return 0;
}
