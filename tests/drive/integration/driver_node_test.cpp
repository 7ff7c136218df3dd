// The CANopen WheelDriver against the simulated CiA 402 nodes, end to end over the virtual bus
// (and, in one test, over the UDP tunnel to a separate drive_sim process): the real protocol,
// real threads, real time. Waits are generous polls, never timing assertions.

#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "drive/can/udp_tunnel.hpp"
#include "drive/can/virtual_bus.hpp"
#include "drive/sim/cia402_node.hpp"
#include "drive/wheel_driver.hpp"

extern char** environ;

namespace drive {
namespace {

using namespace std::chrono_literals;

// Polls `done` every 10 ms for up to `limit`; true when it became true.
bool eventually(const std::function<bool()>& done, std::chrono::milliseconds limit = 5000ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return done();
}

// Sends the same command every 100 ms (well inside the 0.5 s watchdog) for `duration`.
void hold_command(WheelDriver& driver, double v, double omega, std::chrono::milliseconds duration) {
  const auto end = std::chrono::steady_clock::now() + duration;
  while (std::chrono::steady_clock::now() < end) {
    driver.command(v, omega);
    std::this_thread::sleep_for(100ms);
  }
}

struct Rig {
  explicit Rig(std::int32_t initial_position = 0) {
    sim::Cia402NodeOptions left;
    left.node_id = 1;
    left.initial_position_counts = initial_position;
    sim::Cia402NodeOptions right = left;
    right.node_id = 2;
    left_node = &host.add(left);
    right_node = &host.add(right);
    EXPECT_FALSE(host.start());
    driver = make_canopen_driver(*master_bus, config);
    driver->set_encoder_callback([this](const api::WheelSample& s) {
      std::lock_guard<std::mutex> lock(mutex);
      samples.push_back(s);
    });
  }
  ~Rig() {
    driver->stop();
    host.stop();
  }
  std::vector<api::WheelSample> take_samples() {
    std::lock_guard<std::mutex> lock(mutex);
    return samples;
  }

  VirtualBus bus;
  std::unique_ptr<CanBus> node_bus = bus.open("drives");
  std::unique_ptr<CanBus> master_bus = bus.open("master");
  sim::NodeHost host{*node_bus};
  sim::Cia402Node* left_node = nullptr;
  sim::Cia402Node* right_node = nullptr;
  DriverConfig config;
  std::unique_ptr<WheelDriver> driver;
  std::mutex mutex;
  std::vector<api::WheelSample> samples;
};

bool stopped(const sim::Cia402Node& node) { return node.status().velocity_actual == 0; }

TEST(DriverNodeTest, StartUpBringsBothDrivesToOperationEnabled) {
  Rig rig;
  ASSERT_EQ(rig.driver->start(), "");
  const DriverState s = rig.driver->state();
  EXPECT_TRUE(s.enabled);
  EXPECT_EQ(s.stop_reason, StopReason::kNone);
  for (auto* node : {rig.left_node, rig.right_node}) {
    const sim::NodeStatus n = node->status();
    EXPECT_EQ(n.nmt, protocol::NmtState::kOperational);
    EXPECT_EQ(n.state, protocol::DriveState::kOperationEnabled);
    EXPECT_EQ(n.mode, protocol::kModeProfileVelocity);
  }
  // The PDOs the master configured by SDO are what the nodes now exchange.
  EXPECT_TRUE(eventually([&] { return rig.left_node->status().counters.rpdos > 10; }));
  EXPECT_TRUE(eventually([&] { return rig.driver->state().counters.tpdos > 10; }));
}

TEST(DriverNodeTest, DrivesAtTheCommandedSpeedAndOdometryFollows) {
  Rig rig;
  ASSERT_EQ(rig.driver->start(), "");
  const double v = 0.3, r = rig.config.kinematics.wheel_radius_m;
  hold_command(*rig.driver, v, 0.0, 2500ms);  // ramp up, then steady
  const auto samples = rig.take_samples();
  ASSERT_GT(samples.size(), 100u);
  // Over the last second the wheels turn at v / r.
  const api::WheelSample& last = samples.back();
  const api::WheelSample* earlier = nullptr;
  for (const auto& s : samples) {
    if (api::seconds_between(last.t, s.t) <= 1.0) {
      earlier = &s;
      break;
    }
  }
  ASSERT_NE(earlier, nullptr);
  const double dt = api::seconds_between(last.t, earlier->t);
  ASSERT_GT(dt, 0.5);
  EXPECT_NEAR((last.left_rad - earlier->left_rad) / dt, v / r, 0.03 * v / r);
  EXPECT_NEAR((last.right_rad - earlier->right_rad) / dt, v / r, 0.03 * v / r);
  const DriverState s = rig.driver->state();
  EXPECT_NEAR(s.actual.v_mps, v, 0.02);
  // Turning in place: the wheels go opposite ways at omega * track / 2 / r.
  hold_command(*rig.driver, 0.0, 0.8, 2000ms);
  const DriverState t = rig.driver->state();
  EXPECT_NEAR(t.actual.omega_radps, 0.8, 0.05);
  EXPECT_NEAR(t.wheels[0].actual_radps, -0.8 * rig.config.kinematics.track_width_m / 2 / r, 0.1);
  EXPECT_NEAR(t.wheels[1].actual_radps, 0.8 * rig.config.kinematics.track_width_m / 2 / r, 0.1);
}

TEST(DriverNodeTest, WithoutCommandsTheWatchdogStopsTheWheels) {
  Rig rig;
  ASSERT_EQ(rig.driver->start(), "");
  hold_command(*rig.driver, 0.4, 0.0, 1500ms);
  ASSERT_GT(rig.left_node->status().velocity_actual, 0);
  // No more commands: within 0.5 s the ramp to zero begins; the wheels stop.
  EXPECT_TRUE(eventually([&] { return rig.driver->state().watchdog_tripped; }, 3000ms));
  EXPECT_TRUE(eventually([&] { return stopped(*rig.left_node) && stopped(*rig.right_node); }));
  EXPECT_GE(rig.driver->state().counters.watchdog_trips, 1u);
  // A new command drives again (the watchdog does not latch).
  hold_command(*rig.driver, 0.2, 0.0, 1000ms);
  EXPECT_GT(rig.left_node->status().velocity_actual, 0);
}

TEST(DriverNodeTest, EstopLatchesUntilReleased) {
  Rig rig;
  ASSERT_EQ(rig.driver->start(), "");
  hold_command(*rig.driver, 0.4, 0.0, 1000ms);
  rig.driver->estop();
  EXPECT_TRUE(eventually([&] {
    return rig.left_node->status().state == protocol::DriveState::kQuickStopActive ||
           stopped(*rig.left_node);
  }));
  EXPECT_TRUE(eventually([&] { return stopped(*rig.left_node) && stopped(*rig.right_node); }));
  EXPECT_TRUE(rig.driver->state().estop_latched);
  EXPECT_EQ(rig.driver->command(0.4, 0.0), CommandResult::kRefused);
  std::this_thread::sleep_for(300ms);
  EXPECT_TRUE(stopped(*rig.left_node));  // still latched
  EXPECT_EQ(rig.driver->release(), "");
  EXPECT_FALSE(rig.driver->state().estop_latched);
  hold_command(*rig.driver, 0.3, 0.0, 1000ms);
  EXPECT_GT(rig.left_node->status().velocity_actual, 0);
}

TEST(DriverNodeTest, ADriveFaultStopsBothWheelsAndResetRecovers) {
  Rig rig;
  ASSERT_EQ(rig.driver->start(), "");
  hold_command(*rig.driver, 0.4, 0.0, 1000ms);
  rig.left_node->inject_over_current();
  EXPECT_TRUE(eventually([&] { return rig.driver->state().stop_reason == StopReason::kDriveFault; }));
  EXPECT_TRUE(eventually([&] { return stopped(*rig.right_node); }));  // the healthy wheel too
  EXPECT_EQ(rig.left_node->status().error_code, protocol::kErrorOverCurrent);
  EXPECT_NE(rig.driver->state().stop_detail.find("node 1"), std::string::npos) << rig.driver->state().stop_detail;
  rig.driver->reset_faults();
  EXPECT_TRUE(eventually([&] { return rig.left_node->status().state != protocol::DriveState::kFault; }));
  EXPECT_TRUE(eventually([&] { return rig.driver->release().empty(); }));
  hold_command(*rig.driver, 0.3, 0.0, 1000ms);
  EXPECT_GT(rig.left_node->status().velocity_actual, 0);
}

TEST(DriverNodeTest, ALostHeartbeatStopsBothWheels) {
  Rig rig;
  ASSERT_EQ(rig.driver->start(), "");
  hold_command(*rig.driver, 0.4, 0.0, 1000ms);
  rig.right_node->set_heartbeat_paused(true);
  // Keep commanding: only the heartbeat loss may stop the wheels here.
  std::atomic<bool> go{true};
  std::thread commander([&] {
    while (go) {
      rig.driver->command(0.4, 0.0);
      std::this_thread::sleep_for(100ms);
    }
  });
  EXPECT_TRUE(eventually([&] { return rig.driver->state().stop_reason == StopReason::kHeartbeatLost; }));
  EXPECT_TRUE(eventually([&] { return stopped(*rig.left_node) && stopped(*rig.right_node); }));
  go = false;
  commander.join();
  EXPECT_NE(rig.driver->state().stop_detail.find("node 2"), std::string::npos) << rig.driver->state().stop_detail;
}

TEST(DriverNodeTest, ADriveThatIgnoresItsControlwordNeverGetsDriven) {
  // "A node that answers in the wrong state": it acknowledges every controlword but stays in
  // switch on disabled. The driver must not drive, and must say why.
  Rig rig;
  rig.left_node->set_ignore_controlword(true);
  rig.driver->start();
  EXPECT_TRUE(eventually([&] { return rig.driver->state().stop_reason == StopReason::kStartupFailed; }));
  const DriverState s = rig.driver->state();
  EXPECT_FALSE(s.enabled);
  EXPECT_NE(s.stop_detail.find("left switch on disabled"), std::string::npos) << s.stop_detail;
  EXPECT_NE(rig.driver->command(0.3, 0.0), CommandResult::kAccepted);
  std::this_thread::sleep_for(500ms);
  EXPECT_EQ(rig.left_node->status().target_velocity, 0);
  EXPECT_EQ(rig.right_node->status().target_velocity, 0);
  EXPECT_TRUE(stopped(*rig.right_node));
}

TEST(DriverNodeTest, OdometryCrossesTheEncoderWrapAround) {
  // Start 3000 counts short of INT32_MAX: at 0.3 m/s (~3.6 rad/s, ~2400 counts/s) the position
  // wraps within the first seconds.
  Rig rig(2147483647 - 3000);
  ASSERT_EQ(rig.driver->start(), "");
  hold_command(*rig.driver, 0.3, 0.0, 3000ms);
  EXPECT_LT(rig.left_node->status().position_actual, 0);  // it did wrap
  const auto samples = rig.take_samples();
  ASSERT_GT(samples.size(), 100u);
  for (std::size_t k = 1; k < samples.size(); ++k) {
    const double step = samples[k].left_rad - samples[k - 1].left_rad;
    EXPECT_GE(step, -1e-9) << k;  // never backwards
    EXPECT_LT(step, 0.2) << k;    // never a jump
  }
  EXPECT_GT(samples.back().left_rad - samples.front().left_rad, 3.0);
}

TEST(DriverNodeTest, OverTheUdpTunnelToASeparateDrivesimProcess) {
  // The master's port: bound by the kernel on a throwaway socket, then reused for the tunnel.
  UdpTunnelOptions probe;
  probe.bind = UdpEndpoint::parse("127.0.0.1:0");
  probe.peer = UdpEndpoint::parse("127.0.0.1:9");
  std::string master;
  {
    UdpTunnelBus bus(probe);
    ASSERT_FALSE(bus.start());
    master = bus.local_endpoint().to_string();
    bus.stop();
  }
  // drive_sim binds a port of its own choosing and says which on its first line.
  int out[2];
  ASSERT_EQ(pipe(out), 0);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, out[1], STDOUT_FILENO);
  posix_spawn_file_actions_addclose(&actions, out[0]);
  std::vector<std::string> args = {DRIVE_SIM_BIN, "--bind", "127.0.0.1:0", "--peer", master, "--status-s", "0"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, DRIVE_SIM_BIN, &actions, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&actions);
  close(out[1]);
  FILE* from_sim = fdopen(out[0], "r");
  char line[256] = {};
  std::string sim;
  while (sim.empty() && fgets(line, sizeof line, from_sim)) {
    const std::string l(line);
    const auto at = l.find("ready on ");
    if (at != std::string::npos) sim = l.substr(at + 9, l.find_first_of("\r\n", at) - at - 9);
  }
  ASSERT_FALSE(sim.empty()) << "drive_sim did not report its port";

  UdpTunnelOptions mo;
  mo.bind = UdpEndpoint::parse(master);
  mo.peer = UdpEndpoint::parse(sim);
  UdpTunnelBus tunnel(mo);
  DriverConfig config;
  config.boot_timeout = 5000ms;
  auto driver = make_canopen_driver(tunnel, config);
  EXPECT_EQ(driver->start(), "");
  hold_command(*driver, 0.3, 0.0, 2000ms);
  EXPECT_NEAR(driver->state().actual.v_mps, 0.3, 0.03);
  driver->stop();
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  fclose(from_sim);
}

}  // namespace
}  // namespace drive
