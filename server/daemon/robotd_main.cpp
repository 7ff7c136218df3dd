// robotd: the robot's daemon. Loads the configuration (docs/config.md), builds the composition
// (server::daemon::Daemon) and runs until SIGINT/SIGTERM, then stops it cleanly (wheels to zero
// first, threads joined, outputs written).

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <thread>
#include <ctime>

#include <nlohmann/json.hpp>

#include "api/messages_json.hpp"
#include "drive/can/can_bus.hpp"
#include "server/daemon/config.hpp"
#include "server/daemon/daemon.hpp"
#include "server/dds/bridge.hpp"
#include "server/http/handlers.hpp"
#include "server/http/server.hpp"

namespace {

// "host:port" -> the server's options; throws ConfigError.
server::http::ServerOptions listen_options(const std::string& listen, const std::string& doc_root) {
  const auto colon = listen.rfind(':');
  server::http::ServerOptions o;
  try {
    if (colon == std::string::npos || colon == 0) throw std::invalid_argument("no host:port");
    std::size_t used = 0;
    const int port = std::stoi(listen.substr(colon + 1), &used);
    if (used != listen.size() - colon - 1 || port < 0 || port > 65535) throw std::invalid_argument("port");
    o.host = listen.substr(0, colon);
    o.port = static_cast<std::uint16_t>(port);
  } catch (const std::exception&) {
    throw server::daemon::ConfigError("api.listen: \"" + listen + "\" is not HOST:PORT");
  }
  o.doc_root = doc_root;
  return o;
}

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
  bool generated_token = false;  // generated or loaded from the token file: the link carries it
  try {
    const std::string token_file = effective_token_file(config, std::getenv("XDG_STATE_HOME"), std::getenv("HOME"));
    std::string warning;
    const TokenOrigin origin = ensure_token(config, token_file, &warning);
    if (!warning.empty()) log.warn(warning);
    generated_token = origin != TokenOrigin::kGiven;
    if (origin == TokenOrigin::kGenerated) {
      // Printed once, on stdout, so a launcher can pick it up.
      std::printf("robotd: generated API token: %s%s\n", config.api.token.c_str(),
                  token_file.empty() || !warning.empty() ? " (not saved)" : (" (saved to " + token_file + ")").c_str());
    } else if (origin == TokenOrigin::kLoaded) {
      std::printf("robotd: API token from %s\n", token_file.c_str());
    }
    std::fflush(stdout);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "robotd: %s\n", e.what());
    return 2;
  }

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    Daemon daemon(config, log);
    if (const std::string why = daemon.start(); !why.empty()) {
      log.error("cannot start: " + why);
      return 1;
    }
    // The API: handlers over the daemon's StateBus and CommandArbiter, the Beast server on them.
    server::http::HandlerOptions ho;
    ho.token = config.api.token;
    ho.version = version();
    ho.simulation = config.source.kind == SourceKind::kSim;
    ho.openapi_path = ROBOTD_OPENAPI_PATH;
    ho.slam_reset = daemon.slam_reset_callback();
    ho.slam_save_map = [&daemon] { return daemon.save_map(); };
    server::dds::BridgeSlot dds;  // started below, once the goal registry (handlers) exists
    ho.extra_metrics = [&daemon, &dds] { return daemon.metrics_text() + dds.metrics_text(); };
    ho.start_goal = [&daemon](const api::Goal& g) { return daemon.start_goal(g); };
    ho.cancel_goal = [&daemon](const std::string& id) { daemon.cancel_goal(id); };
    ho.clock = drive::steady_now;  // goal stamps on the daemon's one time base, as the state's
    server::http::ApiHandlers handlers(ho, daemon.state_bus(), daemon.arbiter());
    daemon.set_goal_progress_listener([&handlers](const std::string& id, api::GoalStatus status,
                                                   const std::string& reason, double distance_m, double eta_s) {
      handlers.update_goal(id, status, reason, distance_m, eta_s);
    });
    server::http::ServerOptions http_options = listen_options(config.api.listen, config.api.doc_root);
    // A map save (POST /slam/map/save) answers once its file is written: a second io thread
    // serves teleop, the WebSocket and the rest meanwhile (sessions run on strands).
    http_options.threads = 2;
    server::http::Server http(http_options, handlers);
    std::thread http_thread([&http] { http.run(); });
    struct StopDds {  // the bridge goes before the handlers it hands goals to, on every path
      server::dds::BridgeSlot& slot;
      ~StopDds() { slot.reset(); }
    } stop_dds{dds};
    if (config.dds.enabled) {
      // DDS (docs/dds.md): goal_pose goes through the REST goal registry, with its checks,
      // events and counters; cmd_vel straight to the arbiter, as REST teleop does.
      server::dds::BridgeOptions bo;
      bo.domain_id = static_cast<std::uint32_t>(config.dds.domain_id);
      bo.robot_name = config.dds.robot_name;
      bo.cyclone_config = config.dds.config;
      bo.clock = drive::steady_now;
      auto goal_sink = [&handlers, &config](const api::GoalRequest& g) -> std::string {
        server::http::Request r{"POST", "/api/v1/goals",
                                {{"authorization", "Bearer " + config.api.token}, {"content-type", "application/json"}},
                                api::to_json(g).dump()};
        const server::http::Response resp = handlers.handle(r);
        return resp.status / 100 == 2 ? "" : resp.body;
      };
      const std::string why = dds.start(bo, daemon.state_bus(), daemon.arbiter(), goal_sink);
      if (why.empty())
        log.info("dds: domain " + std::to_string(config.dds.domain_id) + ", topics rt/" + config.dds.robot_name +
                 "/{pose,odom,slip,state}, subscribed to cmd_vel and goal_pose");
      else
        log.error("DDS unavailable: " + why + "; REST and the dashboard keep running without it");
    } else {
      log.info("dds: disabled (dds.enabled = false)");
    }
    const std::string url = "http://" + config.api.listen.substr(0, config.api.listen.rfind(':')) + ":" +
                            std::to_string(http.port()) + "/";
    log.info("dashboard: " + url);
    // On stdout for the person who started it: with a generated token, the link carries it
    // (the page moves it to localStorage and out of the address bar).
    std::printf("robotd: dashboard %s%s\n", url.c_str(),
                generated_token ? ("#token=" + config.api.token).c_str() : "");
    std::fflush(stdout);
    while (g_signal == 0) {
      struct timespec ts {0, 50'000'000};
      nanosleep(&ts, nullptr);
    }
    log.info(std::string("signal ") + std::to_string(static_cast<int>(g_signal)) + ": stopping");
    daemon.arbiter().estop();  // wheels to zero first
    dds.reset();
    http.stop();
    http_thread.join();
    daemon.stop();
  } catch (const std::exception& e) {
    log.error(e.what());
    return 1;
  }
  return 0;
}
