// drive_cli: bring up, drive, inspect and reset the two wheel drives by hand.
//
//   drive_cli (--can IFACE | --udp BIND PEER) [options] enable [--seconds S]
//   drive_cli ... drive V OMEGA [--seconds S]
//   drive_cli ... state
//   drive_cli ... reset-faults
//   drive_cli ... estop
//
// enable and drive run the full start-up (robot::drive's CANopen WheelDriver); state,
// reset-faults and estop use SDO only, so they work on a node in any NMT state and leave it there.

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "drive/can/candump_log.hpp"
#include "drive/can/socketcan_bus.hpp"
#include "drive/can/udp_tunnel.hpp"
#include "drive/canopen_driver.hpp"

namespace {

using namespace drive;

void usage() {
  std::fprintf(stderr,
               "usage: drive_cli (--can IFACE | --udp BIND_ADDR:PORT PEER_ADDR:PORT) [options] COMMAND\n"
               "commands:\n"
               "  enable [--seconds S]            start-up, enable both drives, hold zero speed S s (1)\n"
               "  drive V OMEGA [--seconds S]     drive at V m/s, OMEGA rad/s for S s (2), then ramp to zero\n"
               "  state                           NMT state, statusword, mode, error code, position, velocity\n"
               "  reset-faults                    fault reset (controlword bit 7 edge) by SDO\n"
               "  estop                           quick stop (controlword 0x0002) by SDO\n"
               "options:\n"
               "  --left N --right N              node ids (1, 2)\n"
               "  --mode 3|9                      profile velocity (3) or cyclic synchronous velocity (9)\n"
               "  --radius M --track M --gear R --cpr N   wheel radius, track width, gear ratio, counts/motor rev\n"
               "  --right-polarity -1             mirrored right motor\n"
               "  --max-speed RADPS --accel RADPS2 --decel RADPS2 --jerk RADPS3   per-wheel limits\n"
               "  --log FILE                      log every frame, both ways, in candump's log format\n");
}

double number(const std::string& s) {
  std::size_t used = 0;
  const double v = std::stod(s, &used);
  if (used != s.size()) throw std::invalid_argument("not a number: " + s);
  return v;
}

void print_state(const DriverState& s) {
  std::printf("enabled %d  estop %d  watchdog %d  stop: %s%s%s\n", s.enabled, s.estop_latched, s.watchdog_tripped,
              to_string(s.stop_reason), s.stop_detail.empty() ? "" : " - ", s.stop_detail.c_str());
  const char* names[2] = {"left", "right"};
  for (int i = 0; i < 2; ++i) {
    const WheelState& w = s.wheels[i];
    std::printf("  %-5s node %u  nmt 0x%02X%s  %s (sw 0x%04X, mode %d, error 0x%04X)  target %.3f  actual %.3f rad/s  angle %.3f rad\n",
                names[i], w.node_id, static_cast<unsigned>(w.nmt), w.node_lost ? " LOST" : "", to_string(w.axis.state),
                w.axis.statusword, w.axis.mode_display, w.axis.error_code, w.target_radps, w.actual_radps, w.angle_rad);
  }
  std::printf("  commanded v %.3f m/s omega %.3f rad/s; actual v %.3f m/s omega %.3f rad/s\n", s.commanded.v_mps,
              s.commanded.omega_radps, s.actual.v_mps, s.actual.omega_radps);
  const DriverCounters& c = s.counters;
  std::printf("  counters: commands %llu clamped %llu rejected %llu refused %llu cycles %llu tpdos %llu short %llu unknown %llu\n",
              static_cast<unsigned long long>(c.commands), static_cast<unsigned long long>(c.commands_clamped),
              static_cast<unsigned long long>(c.commands_rejected), static_cast<unsigned long long>(c.commands_refused),
              static_cast<unsigned long long>(c.cycles), static_cast<unsigned long long>(c.tpdos),
              static_cast<unsigned long long>(c.short_pdos), static_cast<unsigned long long>(c.unknown_frames));
}

int sdo_only(CanBus& bus, const DriverConfig& config, const std::string& command) {
  canopen::MasterConfig mc;
  mc.node_ids = {config.left_node, config.right_node};
  canopen::Master master(bus, mc);
  if (auto ec = master.start()) {
    std::fprintf(stderr, "drive_cli: bus %s: %s %s\n", bus.name().c_str(), ec.message().c_str(), bus.last_error().c_str());
    return 1;
  }
  int rc = 0;
  for (std::uint8_t node : mc.node_ids) {
    auto check = [&](const canopen::SdoResult& r) {
      if (!r.ok()) {
        std::fprintf(stderr, "drive_cli: %s\n", r.error->message.c_str());
        rc = 1;
      }
      return r.ok();
    };
    if (command == "estop") {
      if (check(master.write<std::uint16_t>(node, protocol::kControlword, 0, protocol::controlword::kQuickStop))) {
        std::printf("node %u: quick stop\n", node);
      }
      continue;
    }
    if (command == "reset-faults") {
      check(master.write<std::uint16_t>(node, protocol::kControlword, 0, 0x0000));
      check(master.write<std::uint16_t>(node, protocol::kControlword, 0, protocol::controlword::kFaultReset));
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    std::uint32_t sw = 0, mode = 0, err = 0, pos = 0, vel = 0;
    if (!check(master.read(node, protocol::kStatusword, 0, 2, sw))) continue;
    master.read(node, protocol::kModesDisplay, 0, 1, mode);
    master.read(node, protocol::kErrorCode, 0, 2, err);
    master.read(node, protocol::kPositionActual, 0, 4, pos);
    master.read(node, protocol::kVelocityActual, 0, 4, vel);
    const canopen::NodeStatus ns = master.node_status(node);
    std::printf("node %u: nmt %s0x%02X  %s (statusword 0x%04X)  mode %d  error 0x%04X  position %d  velocity %d counts/s\n",
                node, ns.seen ? "" : "(no heartbeat yet) ", static_cast<unsigned>(ns.nmt),
                to_string(protocol::decode_statusword(static_cast<std::uint16_t>(sw))), sw,
                static_cast<int>(static_cast<std::int8_t>(mode)), err, static_cast<std::int32_t>(pos), static_cast<std::int32_t>(vel));
  }
  master.stop();
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  std::unique_ptr<CanBus> bus;
  DriverConfig config;
  std::vector<std::string> positional;
  double seconds = -1.0;
  std::string log_path;
  std::string log_interface = "udp0";  // candump's interface field (at most 15 characters)
  try {
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      auto next = [&]() -> const std::string& {
        if (i + 1 >= args.size()) throw std::invalid_argument(a + " needs a value");
        return args[++i];
      };
      if (a == "--can") {
        SocketCanOptions o;
        o.interface = next();
        log_interface = o.interface;
        bus = std::make_unique<SocketCanBus>(o);
      } else if (a == "--udp") {
        UdpTunnelOptions o;
        o.bind = UdpEndpoint::parse(next());
        o.peer = UdpEndpoint::parse(next());
        bus = std::make_unique<UdpTunnelBus>(o);
      } else if (a == "--left") config.left_node = static_cast<std::uint8_t>(number(next()));
      else if (a == "--right") config.right_node = static_cast<std::uint8_t>(number(next()));
      else if (a == "--mode") config.cia402.mode = static_cast<std::int8_t>(number(next()));
      else if (a == "--radius") config.kinematics.wheel_radius_m = number(next());
      else if (a == "--track") config.kinematics.track_width_m = number(next());
      else if (a == "--gear") config.kinematics.gear_ratio = number(next());
      else if (a == "--cpr") config.kinematics.counts_per_motor_rev = number(next());
      else if (a == "--right-polarity") config.kinematics.right_polarity = static_cast<int>(number(next()));
      else if (a == "--max-speed") config.limits.max_velocity_radps = number(next());
      else if (a == "--accel") config.limits.max_accel_radps2 = number(next());
      else if (a == "--decel") config.limits.max_decel_radps2 = number(next());
      else if (a == "--jerk") config.limits.max_jerk_radps3 = number(next());
      else if (a == "--seconds") seconds = number(next());
      else if (a == "--log") log_path = next();
      else if (a == "-h" || a == "--help") {
        usage();
        return 0;
      } else if (a.size() > 2 && a.rfind("--", 0) == 0) throw std::invalid_argument("unknown option " + a);
      else positional.push_back(a);
    }
    if (!bus) throw std::invalid_argument("choose a bus: --can IFACE or --udp BIND PEER");
    if (!log_path.empty()) {  // every frame both ways, in candump's log format
      LoggingBusOptions lo;
      lo.interface = log_interface;
      bus = std::make_unique<LoggingBus>(std::move(bus), std::make_shared<CandumpLog>(log_path), lo);
    }
    if (positional.empty()) throw std::invalid_argument("no command");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "drive_cli: %s\n", e.what());
    usage();
    return 2;
  }
  const std::string command = positional[0];
  if (command == "state" || command == "reset-faults" || command == "estop") return sdo_only(*bus, config, command);
  if (command != "enable" && command != "drive") {
    std::fprintf(stderr, "drive_cli: unknown command %s\n", command.c_str());
    usage();
    return 2;
  }
  double v = 0.0, omega = 0.0;
  try {
    if (command == "drive") {
      if (positional.size() != 3) throw std::invalid_argument("drive needs V OMEGA");
      v = number(positional[1]);
      omega = number(positional[2]);
    }
    auto driver = make_canopen_driver(*bus, config);
    const std::string why = driver->start();
    if (!why.empty()) {
      std::fprintf(stderr, "drive_cli: start-up failed: %s\n", why.c_str());
      print_state(driver->state());
      return 1;
    }
    if (seconds < 0) seconds = command == "drive" ? 2.0 : 1.0;
    const auto t_end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    auto next_print = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() < t_end) {
      const CommandResult r = driver->command(v, omega);
      if (r == CommandResult::kRefused || r == CommandResult::kRejected) break;
      if (std::chrono::steady_clock::now() >= next_print) {
        print_state(driver->state());
        next_print += std::chrono::milliseconds(500);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    // Ramp to zero within the limits, then stop.
    for (int i = 0; i < 500; ++i) {
      driver->command(0.0, 0.0);
      const DriverState s = driver->state();
      if (s.wheels[0].target_radps == 0.0 && s.wheels[1].target_radps == 0.0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    print_state(driver->state());
    const bool ok = driver->state().stop_reason == StopReason::kNone;
    driver->stop();
    return ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "drive_cli: %s\n", e.what());
    return 2;
  }
}
