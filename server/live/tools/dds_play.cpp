// dds_play: publishes a recorded dataset (TUM / EuRoC / this project's layout, read with
// slam::io::DatasetPlayer) as the RealSense ROS 2 driver's topics, at its recorded rate, so that
// robotd's ros2 source is tested and demonstrated without hardware (docs/hardware.md).
//
//   dds_play DATASET_DIR [--rate R] [--robot-name NAME] [--dds-domain N] [--config XML_OR_URI]
//            [--depth-encoding 16UC1|32FC1] [--stamps now|recorded] [--best-effort]
//            [--wait-subscriber SECONDS]
//
// Topics: /camera/color/image_raw, /camera/aligned_depth_to_color/image_raw,
// /camera/color/camera_info (with every frame), /camera/imu, /joint_states (left_wheel_joint,
// right_wheel_joint); with --robot-name NAME under /NAME/ (DDS rt/NAME/camera/...).
// Exit status: 0 at the end of the dataset; 1 when no subscriber matched in time or a write
// failed; 2 on a bad command line; 3 when the dataset or DDS cannot be opened.

#include <chrono>
#include <cmath>
#include <memory>
#include <optional>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <thread>
#include <variant>

#include "server/dds/names.hpp"
#include "server/live/detail/sensor_publisher.hpp"
#include "slam/io/dataset.hpp"

namespace {

volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_signal(int s) { g_signal = s; }

const char* kUsage =
    "usage: dds_play DATASET_DIR [--rate R] [--robot-name NAME] [--dds-domain N] [--config XML_OR_URI]\n"
    "                [--depth-encoding 16UC1|32FC1] [--stamps now|recorded] [--best-effort]\n"
    "                [--wait-subscriber SECONDS]\n"
    "  publishes the dataset as sensor_msgs Image (color, aligned depth), CameraInfo, Imu and\n"
    "  JointState on the RealSense ROS 2 driver's topics, at the recorded rate\n"
    "  --rate            replay speed, x recorded (default: 1)\n"
    "  --robot-name      namespace: /NAME/camera/... (default: none, /camera/...)\n"
    "  --dds-domain      DDS domain id 0..232 (default: 0)\n"
    "  --config          Cyclone DDS XML or file URI (default: CYCLONEDDS_URI / Cyclone's defaults)\n"
    "  --depth-encoding  16UC1 (mm, as the driver; default) or 32FC1 (m)\n"
    "  --stamps          now: the start's Unix time plus the recorded spacing (as the driver; default);\n"
    "                    recorded: the dataset's own stamps. Either way, at --rate below 1 the stamps\n"
    "                    fall behind the wall clock: raise robotd's source.max_stamp_age_s to match\n"
    "  --best-effort     best-effort writers (default: reliable, ROS 2's default profile)\n"
    "  --wait-subscriber wait up to SECONDS for a reader of the color topic before publishing\n"
    "                    (default: 0, publish at once); exit 1 when none came\n";

struct Args {
  std::string dataset;
  double rate = 1.0;
  std::string robot_name;
  long domain = 0;
  std::string config;
  bool depth_float = false;
  bool stamps_now = true;
  bool reliable = true;
  double wait_s = 0.0;
};

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string f = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(f + " needs a value");
      return argv[++i];
    };
    auto number = [&](double lo) {
      const std::string v = value();
      std::size_t used = 0;
      double x = 0;
      try {
        x = std::stod(v, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != v.size() || !(x >= lo) || !std::isfinite(x)) throw std::invalid_argument(f + ": bad value \"" + v + "\"");
      return x;
    };
    if (f == "--rate") {
      a.rate = number(1e-3);
    } else if (f == "--robot-name") {
      a.robot_name = value();
      server::dds::validate_robot_name(a.robot_name);
    } else if (f == "--dds-domain") {
      const double d = number(0);
      if (d > 232 || d != std::floor(d)) throw std::invalid_argument("--dds-domain must be an integer 0..232");
      a.domain = static_cast<long>(d);
    } else if (f == "--config") {
      a.config = value();
    } else if (f == "--depth-encoding") {
      const std::string v = value();
      if (v != "16UC1" && v != "32FC1") throw std::invalid_argument("--depth-encoding is 16UC1 or 32FC1, not " + v);
      a.depth_float = v == "32FC1";
    } else if (f == "--stamps") {
      const std::string v = value();
      if (v != "now" && v != "recorded") throw std::invalid_argument("--stamps is now or recorded, not " + v);
      a.stamps_now = v == "now";
    } else if (f == "--best-effort") {
      a.reliable = false;
    } else if (f == "--wait-subscriber") {
      a.wait_s = number(0);
    } else if (f == "-h" || f == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (!f.empty() && f[0] == '-') {
      throw std::invalid_argument("unknown option " + f);
    } else if (a.dataset.empty()) {
      a.dataset = f;
    } else {
      throw std::invalid_argument("one DATASET_DIR only");
    }
  }
  if (a.dataset.empty()) throw std::invalid_argument("DATASET_DIR is required");
  return a;
}

std::int64_t unix_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  try {
    a = parse(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dds_play: %s\n%s", e.what(), kUsage);
    return 2;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  std::unique_ptr<slam::io::DatasetPlayer> player;
  std::unique_ptr<server::live::detail::SensorPublisher> pub;
  api::CameraIntrinsics k;
  try {
    player = std::make_unique<slam::io::DatasetPlayer>(a.dataset);
    if (player->has_calibration()) k = player->calibration().camera;
    server::live::detail::SensorPublisherOptions po;
    po.domain_id = static_cast<std::uint32_t>(a.domain);
    po.cyclone_config = a.config;
    if (!a.robot_name.empty()) {  // relative names under /NAME/
      po.ros_namespace = a.robot_name;
      for (std::string* t : {&po.color_topic, &po.depth_topic, &po.camera_info_topic, &po.imu_topic, &po.wheels_topic})
        *t = t->substr(1);
    }
    po.reliable = a.reliable;
    po.depth_as_float = a.depth_float;
    pub = std::make_unique<server::live::detail::SensorPublisher>(po);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dds_play: %s\n", e.what());
    return 3;
  }
  if (a.wait_s > 0.0 && !pub->wait_for_subscriber(a.wait_s)) {
    std::fprintf(stderr, "dds_play: no subscriber on the color topic within %g s\n", a.wait_s);
    return 1;
  }

  std::size_t frames = 0, imu = 0, wheels = 0, failed = 0;
  const auto wall0 = std::chrono::steady_clock::now();
  const std::int64_t unix0 = unix_now_ns();
  std::optional<api::Time> t0;
  try {
    while (g_signal == 0) {
      auto s = player->next();
      if (!s) break;
      const api::Time t = slam::io::sample_time(*s);
      if (!t0) {
        t0 = t;
        std::printf("dds_play: first stamp %s s, published as %s\n", t.to_string().c_str(),
                    a.stamps_now ? ("Unix " + api::Time::from_ns(unix0).to_string() + " s").c_str() : "recorded");
        std::fflush(stdout);
      }
      const std::int64_t since_ns = t.ns() - t0->ns();
      std::this_thread::sleep_until(wall0 + std::chrono::nanoseconds(static_cast<std::int64_t>(static_cast<double>(since_ns) / a.rate)));
      // --stamps now: this host's Unix time at the start plus the recorded spacing (never scaled by
      // the rate: the IMU's rates and the wheels' angles must stay consistent with their stamps).
      const std::int64_t stamp = a.stamps_now ? unix0 + since_ns : t.ns();
      bool ok = true;
      if (const auto* f = std::get_if<api::ImageFrame>(&*s)) {
        ok = pub->publish_frame(*f, k, stamp);
        ++frames;
      } else if (const auto* i = std::get_if<api::ImuSample>(&*s)) {
        ok = pub->publish_imu(*i, stamp);
        ++imu;
      } else if (const auto* w = std::get_if<api::WheelSample>(&*s)) {
        ok = pub->publish_wheels(*w, stamp);
        ++wheels;
      }
      if (!ok) ++failed;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dds_play: %s\n", e.what());
    return 3;
  }
  std::printf("dds_play: published %zu frames, %zu IMU samples, %zu wheel samples in %.2f s; %zu writes failed\n", frames,
              imu, wheels, std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count(), failed);
  return failed == 0 ? 0 : 1;
}
