// drive_sim: one or two simulated CiA 402 drive nodes in their own process, standing in for the
// wheel drives. On a UDP tunnel (--bind/--peer) the daemon talks to them as it would to a real
// CAN bus; --demo runs them on an in-process virtual bus with a small built-in master instead.
// Fault injection by commands on stdin ("help" lists them).
#include <poll.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "drive/can/udp_tunnel.hpp"
#include "drive/can/virtual_bus.hpp"
#include "drive/protocol.hpp"
#include "drive/sim/cia402_node.hpp"

namespace {

namespace p = drive::protocol;

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

constexpr const char* kUsage = R"(usage: drive_sim [options]
  --bind ADDR:PORT        UDP tunnel: local address (e.g. 127.0.0.1:20001; port 0 = any,
                          printed on stdout as "drive_sim: ready on ADDR:PORT")
  --peer ADDR:PORT        UDP tunnel: the daemon's address (e.g. 127.0.0.1:20000)
  --demo [SECONDS]        no tunnel: run on an in-process virtual bus with a built-in master
                          that enables the drives and drives them (default 3 s)
  --node ID               a node id 1..127; give it once or twice (default: 1 and 2)
  --counts-per-rev N      encoder counts per motor revolution (default 4096)
  --gear-ratio R          motor revolutions per wheel revolution (default 1)
  --heartbeat-ms MS       default of 0x1017 (default 100)
  --initial-position N    0x6064 at start (default 0; try 2147480000 for the wrap)
  --project-pdos          start with the project's PDO layout instead of the factory one
  --status-s S            print each node's state every S seconds (default 1, 0 = never)
stdin commands: status | fault ID [persistent] | clear ID | hb-stop ID | hb-start ID |
                delay ID MS | ignore-cw ID 0|1 | ignore-nmt ID 0|1 | quit
)";

[[noreturn]] void usage_error(const std::string& what) {
  std::cerr << "drive_sim: " << what << "\n" << kUsage;
  std::exit(2);
}

const char* state_name(p::DriveState s) {
  switch (s) {
    case p::DriveState::kNotReadyToSwitchOn: return "not-ready";
    case p::DriveState::kSwitchOnDisabled: return "switch-on-disabled";
    case p::DriveState::kReadyToSwitchOn: return "ready-to-switch-on";
    case p::DriveState::kSwitchedOn: return "switched-on";
    case p::DriveState::kOperationEnabled: return "operation-enabled";
    case p::DriveState::kQuickStopActive: return "quick-stop";
    case p::DriveState::kFaultReactionActive: return "fault-reaction";
    case p::DriveState::kFault: return "fault";
  }
  return "?";
}

const char* nmt_name(p::NmtState s) {
  switch (s) {
    case p::NmtState::kBootUp: return "boot-up";
    case p::NmtState::kStopped: return "stopped";
    case p::NmtState::kOperational: return "operational";
    case p::NmtState::kPreOperational: return "pre-operational";
  }
  return "?";
}

void print_status(const std::vector<drive::sim::Cia402Node*>& nodes) {
  for (auto* n : nodes) {
    const auto s = n->status();
    std::fprintf(stderr,
                 "node %u: nmt %s, %s (sw 0x%04X, cw 0x%04X), mode %d, target %d, velocity %d counts/s, "
                 "position %d, current %.2f A, error 0x%04X; rx %llu (sdo %llu, rpdo %llu, sync %llu, ignored %llu)\n",
                 n->options().node_id, nmt_name(s.nmt), state_name(s.state), s.statusword, s.controlword, s.mode,
                 s.target_velocity, s.velocity_actual, s.position_actual, s.current_a, s.error_code,
                 static_cast<unsigned long long>(s.counters.frames),
                 static_cast<unsigned long long>(s.counters.sdo_requests),
                 static_cast<unsigned long long>(s.counters.rpdos), static_cast<unsigned long long>(s.counters.syncs),
                 static_cast<unsigned long long>(s.counters.rpdos_short + s.counters.rpdos_not_operational +
                                                 s.counters.nmt_ignored + s.counters.sdo_ignored));
  }
}

drive::sim::Cia402Node* find_node(const std::vector<drive::sim::Cia402Node*>& nodes, int id) {
  for (auto* n : nodes) {
    if (n->options().node_id == id) return n;
  }
  return nullptr;
}

// One stdin command; false on "quit".
bool run_command(const std::string& line, const std::vector<drive::sim::Cia402Node*>& nodes) {
  std::istringstream in(line);
  std::string cmd;
  int id = 0;
  in >> cmd;
  if (cmd.empty()) return true;
  if (cmd == "quit" || cmd == "exit") return false;
  if (cmd == "status") {
    print_status(nodes);
    return true;
  }
  if (cmd == "help") {
    std::cerr << kUsage;
    return true;
  }
  in >> id;
  drive::sim::Cia402Node* n = find_node(nodes, id);
  if (!n) {
    std::cerr << "drive_sim: '" << line << "': no such command or node (help lists them)\n";
    return true;
  }
  std::string arg;
  in >> arg;
  if (cmd == "fault") {
    n->inject_over_current(arg == "persistent");
  } else if (cmd == "clear") {
    n->clear_over_current();
  } else if (cmd == "hb-stop") {
    n->set_heartbeat_paused(true);
  } else if (cmd == "hb-start") {
    n->set_heartbeat_paused(false);
  } else if (cmd == "delay") {
    n->set_tpdo_delay(std::chrono::milliseconds(std::atoi(arg.c_str())));
  } else if (cmd == "ignore-cw") {
    n->set_ignore_controlword(arg == "1");
  } else if (cmd == "ignore-nmt") {
    n->set_ignore_nmt(arg == "1");
  } else {
    std::cerr << "drive_sim: unknown command '" << cmd << "' (help lists them)\n";
    return true;
  }
  std::cerr << "drive_sim: node " << id << ": " << line << "\n";
  return true;
}

// The demo's master: enables every node in profile velocity through the project PDO layout and
// drives them at opposite speeds, SYNC every 10 ms.
void run_demo_master(drive::CanBus& master, const std::vector<drive::sim::Cia402Node*>& nodes, double seconds) {
  auto send = [&](std::uint32_t id, std::vector<std::uint8_t> bytes) {
    can_frame f = drive::make_frame(id, {});
    f.can_dlc = static_cast<std::uint8_t>(bytes.size());
    std::copy(bytes.begin(), bytes.end(), f.data);
    master.send(f);
  };
  send(p::kNmt, {static_cast<std::uint8_t>(p::NmtCommand::kStart), 0});
  const std::uint16_t sequence[] = {p::controlword::kShutdown, p::controlword::kSwitchOn,
                                    p::controlword::kEnableOperation};
  for (std::uint16_t cw : sequence) {
    for (auto* n : nodes) {
      send(p::kRpdo1Base + n->options().node_id,
           {static_cast<std::uint8_t>(cw), static_cast<std::uint8_t>(cw >> 8), static_cast<std::uint8_t>(p::kModeProfileVelocity)});
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  int sign = 1;
  for (auto* n : nodes) {
    const std::int32_t target = sign * static_cast<std::int32_t>(n->options().encoder_counts_per_rev * 2);  // 2 rev/s
    const auto u = static_cast<std::uint32_t>(target);
    send(p::kRpdo2Base + n->options().node_id,
         {static_cast<std::uint8_t>(u), static_cast<std::uint8_t>(u >> 8), static_cast<std::uint8_t>(u >> 16),
          static_cast<std::uint8_t>(u >> 24)});
    sign = -sign;
  }
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  auto next_print = std::chrono::steady_clock::now();
  while (!g_stop && std::chrono::steady_clock::now() < end) {
    send(p::kSync, {});
    if (std::chrono::steady_clock::now() >= next_print) {
      print_status(nodes);
      next_print += std::chrono::milliseconds(500);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> ids;
  drive::sim::Cia402NodeOptions base;
  std::string bind, peer;
  bool demo = false;
  double demo_seconds = 3.0;
  double status_s = 1.0;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) usage_error(a + " needs a value");
        return argv[++i];
      };
      if (a == "--bind") bind = value();
      else if (a == "--peer") peer = value();
      else if (a == "--demo") {
        demo = true;
        if (i + 1 < argc && argv[i + 1][0] != '-') demo_seconds = std::stod(argv[++i]);
      } else if (a == "--node") ids.push_back(std::stoi(value()));
      else if (a == "--counts-per-rev") base.encoder_counts_per_rev = std::stod(value());
      else if (a == "--gear-ratio") base.gear_ratio = std::stod(value());
      else if (a == "--heartbeat-ms") base.heartbeat_period = std::chrono::milliseconds(std::stoi(value()));
      else if (a == "--initial-position") base.initial_position_counts = static_cast<std::int32_t>(std::stoll(value()));
      else if (a == "--project-pdos") base.project_pdo_defaults = true;
      else if (a == "--status-s") status_s = std::stod(value());
      else if (a == "-h" || a == "--help") {
        std::cout << kUsage;
        return 0;
      } else usage_error("unknown option " + a);
    }
  } catch (const std::exception& e) {
    usage_error(std::string("bad value: ") + e.what());
  }
  if (ids.empty()) ids = {1, 2};
  if (ids.size() > 2) usage_error("at most two nodes");
  if (demo == !(bind.empty() && peer.empty())) usage_error("give either --bind and --peer, or --demo");
  if (!demo && (bind.empty() || peer.empty())) usage_error("the UDP tunnel needs both --bind and --peer");
  if (demo) base.project_pdo_defaults = true;  // the demo's master does not configure PDOs

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  std::unique_ptr<drive::VirtualBus> virtual_bus;
  std::unique_ptr<drive::CanBus> bus, demo_master;
  drive::UdpTunnelBus* udp = nullptr;
  try {
    if (demo) {
      virtual_bus = std::make_unique<drive::VirtualBus>();
      bus = virtual_bus->open("drive_sim");
      demo_master = virtual_bus->open("demo-master");
    } else {
      drive::UdpTunnelOptions t;
      t.bind = drive::UdpEndpoint::parse(bind);
      t.peer = drive::UdpEndpoint::parse(peer);
      auto tunnel = std::make_unique<drive::UdpTunnelBus>(t);
      udp = tunnel.get();
      bus = std::move(tunnel);
    }
  } catch (const std::exception& e) {
    usage_error(e.what());
  }

  drive::sim::NodeHost host(*bus);
  try {
    for (int id : ids) {
      drive::sim::Cia402NodeOptions o = base;
      o.node_id = static_cast<std::uint8_t>(id);
      if (id < 1 || id > 127) usage_error("node id " + std::to_string(id) + " outside 1..127");
      host.add(o);
    }
  } catch (const std::exception& e) {
    usage_error(e.what());
  }
  if (demo_master) demo_master->start();
  if (auto ec = host.start()) {
    std::cerr << "drive_sim: cannot start " << bus->name() << ": " << ec.message()
              << (bus->last_error().empty() ? "" : " (" + bus->last_error() + ")") << "\n";
    return 1;
  }
  std::cerr << "drive_sim: " << ids.size() << " node(s) on " << bus->name() << "\n";
  // One line on stdout for whoever started us (the port, when --bind asked for port 0).
  if (udp) std::cout << "drive_sim: ready on " << udp->local_endpoint().to_string() << std::endl;
  const auto nodes = host.nodes();

  if (demo) {
    run_demo_master(*demo_master, nodes, demo_seconds);
  } else {
    auto next_status = std::chrono::steady_clock::now();
    std::string pending;
    bool stdin_open = true;
    while (!g_stop) {
      pollfd pfd{STDIN_FILENO, POLLIN, 0};
      const int r = stdin_open ? ::poll(&pfd, 1, 100) : (::usleep(100'000), 0);
      if (r > 0) {
        char buf[256];
        const ssize_t n = ::read(STDIN_FILENO, buf, sizeof buf);
        if (n <= 0) {
          stdin_open = false;  // stdin closed (e.g. run in the background): keep running
        } else {
          pending.append(buf, static_cast<std::size_t>(n));
          for (std::size_t nl; (nl = pending.find('\n')) != std::string::npos;) {
            const std::string line = pending.substr(0, nl);
            pending.erase(0, nl + 1);
            if (!run_command(line, nodes)) g_stop = true;
          }
        }
      }
      if (status_s > 0 && std::chrono::steady_clock::now() >= next_status) {
        print_status(nodes);
        next_status += std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(status_s));
      }
    }
  }
  host.stop();
  if (demo_master) demo_master->stop();
  print_status(nodes);
  return 0;
}
