// robotd: the robot's daemon. Loads the configuration (docs/config.md), builds the composition
// (server::daemon::Daemon) and runs until SIGINT/SIGTERM, then stops it cleanly (wheels to zero
// first, threads joined, outputs written).

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "server/daemon/config.hpp"
#include "server/daemon/daemon.hpp"

namespace {

// The signal handler only records the signal; main's wait loop sees it and stops the daemon.
volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_signal(int signal) { g_signal = signal; }

}  // namespace

int main(int argc, char** argv) {
  using namespace server::daemon;
  Config config;
  try {
    const CommandLine cl = parse_command_line(argc, argv);
    if (cl.help) {
      std::fputs(usage().c_str(), stdout);
      return 0;
    }
    if (cl.version) {
      std::printf("robotd %s\n", version());
      return 0;
    }
    config = resolve_config(cl, std::getenv("ROBOTD_TOKEN"));
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "robotd: %s\n", e.what());
    return 2;
  }
  const Logger log(config.log_level);
  log.info(std::string("robotd ") + version());
  if (ensure_token(config)) {
    // Printed once, on stdout, so a launcher can pick it up; it is not persisted.
    std::printf("robotd: generated API token: %s\n", config.api.token.c_str());
    std::fflush(stdout);
  }

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    Daemon daemon(config, log);
    if (const std::string why = daemon.start(); !why.empty()) {
      log.error("cannot start: " + why);
      return 1;
    }
    // The HTTP/WebSocket server (server/http) is not wired yet: it will be started here with
    // daemon.state_bus(), daemon.arbiter(), daemon.slam_reset_callback() and config.api
    // (listen, token, doc_root).
    log.warn("no HTTP/WebSocket API in this build yet (server/http pending); api.listen " +
             config.api.listen + " is not served");
    while (g_signal == 0) {
      struct timespec ts {0, 50'000'000};
      nanosleep(&ts, nullptr);
    }
    log.info(std::string("signal ") + std::to_string(static_cast<int>(g_signal)) + ": stopping");
    daemon.stop();
  } catch (const std::exception& e) {
    log.error(e.what());
    return 1;
  }
  return 0;
}
