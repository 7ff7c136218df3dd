// Benchmarks of the simulator (issue 3), results in bench/RESULTS.md:
//   record  - records a 30 s scenario with all sensors (640x480 RGB-D at 30 Hz, IMU 200 Hz,
//             encoders 100 Hz) and reports the wall time; target < 30 s.
//   live    - runs LiveWorld in real time with rendering for a while and reports the frame rate
//             reached and the CPU time used per wall second; target 30 Hz within one core.
//
//   sim_bench record [--scenario NAME] [--seconds S] [--out DIR]
//   sim_bench live [--scenario NAME] [--seconds S]

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>

#include "sim/live_world.hpp"
#include "sim/recorder.hpp"
#include "sim/scenario.hpp"

namespace {

double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: sim_bench record|live [--scenario NAME] [--seconds S] [--out DIR]\n");
    return 2;
  }
  const std::string mode = argv[1];
  std::string scenario = "in_ge_quad";
  double seconds = mode == "record" ? 30.0 : 20.0;
  std::filesystem::path out = std::filesystem::temp_directory_path() / "robotd_sim_bench";
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--scenario") scenario = v;
    else if (k == "--seconds") seconds = std::stod(v);
    else if (k == "--out") out = v;
    else {
      std::fprintf(stderr, "sim_bench: unknown option %s\n", k.c_str());
      return 2;
    }
  }
  if (mode == "record") {
    sim::Scenario s = sim::make_scenario(scenario, {});
    s.duration_s = std::min(seconds, s.duration_s);
    std::filesystem::remove_all(out);
    sim::RecordOptions ro;
    const double w0 = now_s(), c0 = cpu_seconds();
    const sim::RecordReport r = sim::record_scenario(s, out, ro);
    const double wall = now_s() - w0, cpu = cpu_seconds() - c0;
    std::uintmax_t bytes = 0;
    for (const auto& e : std::filesystem::recursive_directory_iterator(out)) {
      if (e.is_regular_file()) bytes += e.file_size();
    }
    std::printf("record %s: %.1f s simulated, %zu frames, %zu IMU, %zu wheel samples in %.2f s wall "
                "(%.2fx real time), %.2f s CPU, %.0f MB written\n",
                scenario.c_str(), r.sim_duration_s, r.frames, r.imu_samples, r.wheel_samples, wall,
                r.sim_duration_s / wall, cpu, bytes / 1e6);
    std::filesystem::remove_all(out);
    return 0;
  }
  if (mode == "live") {
    sim::LiveWorldOptions o;
    o.scenario = scenario;
    std::size_t frames = 0;
    sim::LiveCallbacks cb;
    cb.on_frame = [&](const api::ImageFrame&) { ++frames; };
    sim::LiveWorld live(o, cb);
    live.set_wheel_speeds(3.0, 3.5);  // a gentle curve
    const double w0 = now_s(), c0 = cpu_seconds();
    live.start();
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    live.stop();
    const double wall = now_s() - w0, cpu = cpu_seconds() - c0;
    std::printf("live %s: %.2f s simulated in %.2f s wall, %zu frames (%.1f Hz), CPU %.2f s = %.0f%% of one core\n",
                scenario.c_str(), live.time_s(), wall, frames, frames / wall, cpu, 100.0 * cpu / wall);
    return 0;
  }
  std::fprintf(stderr, "sim_bench: unknown mode %s\n", mode.c_str());
  return 2;
}
