// slam_run: runs an estimation pipeline over a recorded dataset folder and writes the estimated
// trajectory in TUM format.
//
//   slam_run DATASET [--pipeline odometry|wheels] [--out FILE]
//
// Pipelines so far: `odometry` (wheel encoders + gyro yaw, the baseline the visual pipelines
// must beat) and `wheels` (encoders alone). The trajectory is the body's, T_world_body, with the
// world frame at the body's start pose: compare it with the dataset's groundtruth_body.txt.

#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <optional>
#include <string>
#include <variant>

#include "slam/io/dataset.hpp"
#include "slam/io/trajectory.hpp"
#include "slam/odometry/wheel_odometry.hpp"

namespace {

constexpr const char* kUsage = "usage: slam_run DATASET [--pipeline odometry|wheels] [--out FILE]\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Args {
  std::filesystem::path dataset;
  std::string pipeline = "odometry";
  std::filesystem::path out = "estimate.txt";
};

Args parse(int argc, char** argv) {
  Args a;
  bool have_dataset = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--pipeline") a.pipeline = value();
    else if (arg == "--out") a.out = value();
    else if (!arg.empty() && arg[0] == '-') throw UsageError("unknown option '" + arg + "'");
    else if (have_dataset) throw UsageError("more than one dataset given");
    else {
      a.dataset = arg;
      have_dataset = true;
    }
  }
  if (!have_dataset) throw UsageError("no dataset folder given");
  if (a.pipeline != "odometry" && a.pipeline != "wheels") {
    throw UsageError("unknown pipeline '" + a.pipeline + "' (odometry, wheels)");
  }
  return a;
}

int run(const Args& a) {
  slam::io::PlayerOptions po;
  po.decode_images = false;  // the odometry pipelines do not look at the camera
  slam::io::DatasetPlayer player(a.dataset, po);
  if (!player.files().wheels) {
    throw std::runtime_error(a.dataset.string() + ": the " + a.pipeline + " pipeline needs wheels.txt");
  }
  auto options = slam::odometry::WheelOdometryOptions::from_calibration(player.calibration());
  options.use_gyro = a.pipeline == "odometry";
  slam::odometry::WheelOdometry odometry(options);
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t imu = 0, wheels = 0, frames = 0;
  while (auto sample = player.next()) {
    if (const auto* s = std::get_if<api::ImuSample>(&*sample)) {
      odometry.push(*s);
      ++imu;
    } else if (const auto* w = std::get_if<api::WheelSample>(&*sample)) {
      odometry.push(*w);
      ++wheels;
    } else {
      ++frames;  // the odometry pipelines do not look at images
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  slam::io::write_tum_trajectory(a.out, odometry.trajectory());
  for (const auto& w : player.report().warnings) std::fprintf(stderr, "slam_run: warning: %s\n", w.c_str());
  std::printf("slam_run: %s on %s: %zu wheel, %zu IMU samples (%zu frames not used) in %.2f s -> %s "
              "(%zu poses, T_world_body)\n",
              a.pipeline.c_str(), a.dataset.c_str(), wheels, imu, frames, wall, a.out.c_str(),
              odometry.trajectory().size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse(argc, argv));
  } catch (const UsageError& e) {
    std::fprintf(stderr, "slam_run: %s\n%s", e.what(), kUsage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "slam_run: %s\n", e.what());
    return 1;
  }
}
