#pragma once
// Helpers of the live-input tests that run robotd's Daemon against dds_play: a recorded sequence
// of their own (never /work/data-sim), the loopback Cyclone configuration and a domain id of the
// process's own, child processes, a config with the ros2 source on dds_play's topics.

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "server/daemon/config.hpp"
#include "server/daemon/logger.hpp"
#include "sim/recorder.hpp"
#include "sim/scenario.hpp"

extern char** environ;

namespace live_test {

namespace fs = std::filesystem;

/// A domain id for this test process, offset by `k` (20..219).
inline std::uint32_t test_domain(int k) {
  return static_cast<std::uint32_t>(20 + (static_cast<int>(::getpid()) * 7 + k) % 200);
}
inline std::string loopback_uri() { return std::string("file://") + ROBOT_DDS_LOOPBACK_XML; }

/// `seconds` of in_ge_quad recorded into the temp folder `name` (once; reused by later runs).
inline fs::path record(const std::string& name, double seconds) {
  return sim::record_once("in_ge_quad", seconds, fs::temp_directory_path() / name);
}

/// Starts `args` (args[0]: the binary) with stdout (and stderr) on `out_fd` when >= 0; -1 on failure.
inline pid_t spawn(const std::vector<std::string>& args, int out_fd = -1) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  if (out_fd >= 0) {
    posix_spawn_file_actions_adddup2(&fa, out_fd, STDOUT_FILENO);
    posix_spawn_file_actions_adddup2(&fa, out_fd, STDERR_FILENO);
  }
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : -1;
}

/// Waits for `pid`; its exit status, -1 when it did not exit normally.
inline int wait_exit(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/// SIGTERM, then wait.
inline void end(pid_t pid) {
  if (pid <= 0) return;
  ::kill(pid, SIGTERM);
  wait_exit(pid);
}

inline server::daemon::Logger stderr_logger() {
  return server::daemon::Logger(server::daemon::LogLevel::kInfo, [](server::daemon::LogLevel, const std::string& line) {
    std::fprintf(stderr, "%s\n", line.c_str());
  });
}

/// The ros2 source on dds_play's topics for `--robot-name name` (relative names under
/// /<name>/), reliable, on `domain` over loopback, with the recording's calibration; no bridge.
inline server::daemon::Config ros2_config(const fs::path& dataset, const std::string& name, std::uint32_t domain) {
  server::daemon::Config c;
  c.source.kind = server::daemon::SourceKind::kRos2;
  c.source.calibration_path = (dataset / "calibration.json").string();
  for (std::string* t : {&c.source.color_topic, &c.source.depth_topic, &c.source.camera_info_topic,
                         &c.source.imu_topic, &c.source.wheels_topic})
    *t = t->substr(1);
  c.source.reliable = true;  // ~1.5 MB a frame on loopback: retransmit, never lose a fragment
  c.dds.enabled = false;     // no bridge; the ros2 source has its own participant
  c.dds.robot_name = name;
  c.dds.domain_id = static_cast<int>(domain);
  c.dds.config = loopback_uri();
  c.api.token = "test";
  return c;
}

}  // namespace live_test
