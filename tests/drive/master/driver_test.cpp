#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <mutex>
#include <numbers>
#include <vector>

#include "drive/canopen_driver.hpp"
#include "testing/fake_node.hpp"
#include "test_support.hpp"

namespace drive {
namespace {

using drive::testing::FakeNode;
using protocol::DriveState;
using protocol::NmtCommand;

/// Two fake drives on a virtual bus; the test steps the SYNC cycle with a fake clock.
class DriverTest : public ::testing::Test {
 protected:
  DriverTest() {
    config.sync_thread = false;
    config.clock = clock.clock();
    config.heartbeat_consumer_time = std::chrono::milliseconds(50);
    config.boot_timeout = std::chrono::milliseconds(1000);
    config.kinematics.wheel_radius_m = 0.1;
    config.kinematics.track_width_m = 0.5;
    config.kinematics.gear_ratio = 10.0;
    config.kinematics.counts_per_motor_rev = 1000.0;
    config.log = [this](const std::string& line) {
      std::lock_guard<std::mutex> lock(log_mutex);
      log.push_back(line);
    };
  }
  ~DriverTest() override { driver.reset(); }  // it logs while stopping
  void make() { driver = std::make_unique<CanopenDriver>(*endpoint, config); }
  void start() {
    make();
    left.power_on();
    right.power_on();
    ASSERT_EQ(driver->start(), "");
    bus.flush();
  }
  void step(int n = 1) {
    for (int i = 0; i < n; ++i) {
      clock.advance(0.01);
      driver->tick();
      bus.flush();
    }
  }
  void start_enabled() {
    start();
    for (int i = 0; i < 20 && !driver->state().enabled; ++i) step();
    ASSERT_TRUE(driver->state().enabled);
  }
  /// Counts/s per wheel rad/s.
  double cps() const { return 1000.0 * 10.0 / (2 * std::numbers::pi); }

  drive::testing::FakeClock clock;
  VirtualBus bus{clock.clock()};
  std::unique_ptr<CanBus> endpoint = bus.open("master");
  FakeNode left{bus, 1};
  FakeNode right{bus, 2};
  DriverConfig config;
  std::unique_ptr<CanopenDriver> driver;
  std::mutex log_mutex;
  std::vector<std::string> log;
};

TEST_F(DriverTest, StartupConfiguresPdosExactlyAsCia301AndStartsTheNodes) {
  start();
  for (FakeNode* n : {&left, &right}) {
    const std::uint32_t id = n == &left ? 1 : 2;
    const auto w = n->writes();
    std::vector<std::tuple<std::uint16_t, std::uint8_t, std::uint32_t>> got;
    for (const auto& x : w) got.emplace_back(x.index, x.sub, x.value());
    const std::vector<std::tuple<std::uint16_t, std::uint8_t, std::uint32_t>> expected = {
        {0x1017, 0, 100},
        // RPDO1: controlword + modes of operation
        {0x1400, 1, 0x80000200 + id}, {0x1600, 0, 0}, {0x1600, 1, 0x60400010}, {0x1600, 2, 0x60600008},
        {0x1600, 0, 2}, {0x1400, 2, 1}, {0x1400, 1, 0x200 + id},
        // RPDO2: target velocity
        {0x1401, 1, 0x80000300 + id}, {0x1601, 0, 0}, {0x1601, 1, 0x60FF0020}, {0x1601, 0, 1}, {0x1401, 2, 1},
        {0x1401, 1, 0x300 + id},
        // TPDO1: statusword + modes display, every SYNC
        {0x1800, 1, 0x80000180 + id}, {0x1A00, 0, 0}, {0x1A00, 1, 0x60410010}, {0x1A00, 2, 0x60610008},
        {0x1A00, 0, 2}, {0x1800, 2, 1}, {0x1800, 1, 0x180 + id},
        // TPDO2: position actual + velocity actual, every SYNC
        {0x1801, 1, 0x80000280 + id}, {0x1A01, 0, 0}, {0x1A01, 1, 0x60640020}, {0x1A01, 2, 0x606C0020},
        {0x1A01, 0, 2}, {0x1801, 2, 1}, {0x1801, 1, 0x280 + id},
        {0x6060, 0, 3},
    };
    ASSERT_GE(got.size(), expected.size());
    for (std::size_t i = 0; i < expected.size(); ++i) EXPECT_EQ(got[i], expected[i]) << "write " << i << " node " << id;
    // Then the profile parameters, and nothing else.
    EXPECT_EQ(std::get<0>(got[expected.size()]), 0x6083);
    EXPECT_EQ(n->nmt_commands(NmtCommand::kStart), 1);
    EXPECT_EQ(n->nmt(), protocol::NmtState::kOperational);
    EXPECT_EQ(n->mode(), 3);
  }
  const DriverState s = driver->state();
  EXPECT_EQ(s.stop_reason, StopReason::kNone);
  EXPECT_FALSE(s.enabled);  // enabling happens over PDOs in the SYNC cycles
}

TEST_F(DriverTest, ASilentNodeIsResetAndMustBootUp) {
  make();  // the nodes powered up before the driver listened: no boot-up seen
  left.power_on();
  right.power_on();
  bus.flush();
  ASSERT_EQ(driver->start(), "");
  EXPECT_EQ(left.nmt_commands(NmtCommand::kResetCommunication), 1);
  EXPECT_EQ(right.nmt_commands(NmtCommand::kResetCommunication), 1);
}

TEST_F(DriverTest, StartupFailsClearlyWithoutTheNode) {
  config.right_node = 9;  // nobody answers
  config.boot_timeout = std::chrono::milliseconds(100);
  make();
  left.power_on();
  const std::string why = driver->start();
  EXPECT_NE(why.find("node 9: no boot-up"), std::string::npos) << why;
  EXPECT_EQ(driver->state().stop_reason, StopReason::kStartupFailed);
  EXPECT_EQ(driver->command(0.1, 0.0), CommandResult::kRefused);
}

TEST_F(DriverTest, StartupFailsOnAnSdoAbortWithItsText) {
  left.abort_on(0x1600, 2, static_cast<std::uint32_t>(protocol::SdoAbort::kCannotMapToPdo));
  make();
  left.power_on();
  right.power_on();
  const std::string why = driver->start();
  EXPECT_NE(why.find("Object cannot be mapped to the PDO"), std::string::npos) << why;
}

TEST_F(DriverTest, Cia402EnableWalk) {
  start_enabled();
  for (FakeNode* n : {&left, &right}) {
    const auto cw = n->controlwords();
    std::vector<std::uint16_t> distinct;
    for (auto c : cw) {
      if (distinct.empty() || distinct.back() != c) distinct.push_back(c);
    }
    EXPECT_EQ(distinct, (std::vector<std::uint16_t>{0x06, 0x07, 0x0F}));
    EXPECT_EQ(n->drive_state(), DriveState::kOperationEnabled);
  }
  const DriverState s = driver->state();
  EXPECT_EQ(s.wheels[0].axis.state, DriveState::kOperationEnabled);
  EXPECT_EQ(s.wheels[1].nmt, protocol::NmtState::kOperational);
  EXPECT_EQ(s.wheels[0].axis.mode_display, 3);
}

TEST_F(DriverTest, CyclicSynchronousVelocityIsSelectable) {
  config.cia402.mode = protocol::kModeCyclicSyncVelocity;
  start_enabled();
  EXPECT_EQ(left.mode(), 9);
  EXPECT_EQ(driver->state().wheels[1].axis.mode_display, 9);
}

TEST_F(DriverTest, DrivesAtTheCommandedSpeedAndOdometryFollows) {
  config.kinematics.right_polarity = -1;  // mirrored right motor
  std::mutex m;
  std::vector<api::WheelSample> samples;
  start_enabled();
  driver->set_encoder_callback([&](const api::WheelSample& s) {
    std::lock_guard<std::mutex> lock(m);
    samples.push_back(s);
  });
  // 0.2 m/s, 0.4 rad/s: left (0.2 - 0.1) / 0.1 = 1 rad/s, right (0.2 + 0.1) / 0.1 = 3 rad/s.
  for (int i = 0; i < 300; ++i) {
    EXPECT_EQ(driver->command(0.2, 0.4), CommandResult::kAccepted);
    step();
  }
  const DriverState s = driver->state();
  EXPECT_NEAR(s.wheels[0].target_radps, 1.0, 1e-9);
  EXPECT_NEAR(s.wheels[1].target_radps, 3.0, 1e-9);
  EXPECT_NEAR(left.target_velocity(), std::lround(1.0 * cps()), 1);
  EXPECT_NEAR(right.target_velocity(), -std::lround(3.0 * cps()), 1);
  EXPECT_NEAR(s.actual.v_mps, 0.2, 1e-3);
  EXPECT_NEAR(s.actual.omega_radps, 0.4, 1e-3);
  std::lock_guard<std::mutex> lock(m);
  ASSERT_GT(samples.size(), 250u);
  // Over the last second (at speed): 1 rad and 3 rad, both forward.
  const auto& a = samples[samples.size() - 101];
  const auto& b = samples.back();
  EXPECT_NEAR(b.left_rad - a.left_rad, 1.0, 1e-3);
  EXPECT_NEAR(b.right_rad - a.right_rad, 3.0, 1e-3);
  EXPECT_NEAR(seconds_between(b.t, a.t), 1.0, 1e-9);  // stamped with the SYNC times
  EXPECT_EQ(b.t, s.last_sync);
}

TEST_F(DriverTest, OdometryAcrossTheEncoderWrapAt2To31) {
  left.set_position(std::numeric_limits<std::int32_t>::max() - 2000);
  right.set_position(std::numeric_limits<std::int32_t>::min() + 2000);
  config.kinematics.right_polarity = -1;  // right counts go down while driving forward: wraps below
  std::vector<api::WheelSample> samples;
  std::mutex m;
  start_enabled();
  driver->set_encoder_callback([&](const api::WheelSample& s) {
    std::lock_guard<std::mutex> lock(m);
    samples.push_back(s);
  });
  for (int i = 0; i < 200; ++i) {
    driver->command(0.5, 0.0);  // 5 rad/s = ~7958 counts/s: crosses the wrap in well under 2 s
    step();
  }
  std::lock_guard<std::mutex> lock(m);
  ASSERT_GT(samples.size(), 150u);
  for (std::size_t i = 1; i < samples.size(); ++i) {
    EXPECT_GE(samples[i].left_rad, samples[i - 1].left_rad);
    EXPECT_LT(samples[i].left_rad - samples[i - 1].left_rad, 0.1);  // no jump of 2^32 counts
    EXPECT_GE(samples[i].right_rad, samples[i - 1].right_rad);
    EXPECT_LT(samples[i].right_rad - samples[i - 1].right_rad, 0.1);
  }
  EXPECT_GT(samples.back().left_rad, 2000.0 / cps() * 1.5);  // went past the wrap
  EXPECT_NEAR(samples.back().left_rad, samples.back().right_rad, 1e-6);
}

TEST_F(DriverTest, FaultStopsBothWheelsThenResetWithBoundedRetries) {
  config.cia402.max_fault_resets = 3;
  config.cia402.fault_reset_wait_cycles = 3;
  start_enabled();
  for (int i = 0; i < 50; ++i) {
    driver->command(0.3, 0.0);
    step();
  }
  left.inject_fault(protocol::kErrorOverCurrent);
  step(3);
  DriverState s = driver->state();
  EXPECT_EQ(s.stop_reason, StopReason::kDriveFault);
  EXPECT_NE(s.stop_detail.find("node 1"), std::string::npos) << s.stop_detail;
  EXPECT_NE(s.stop_detail.find("0x2310"), std::string::npos) << s.stop_detail;
  EXPECT_EQ(s.wheels[0].axis.error_code, protocol::kErrorOverCurrent);
  EXPECT_EQ(right.controlwords().back(), protocol::controlword::kQuickStop);  // the healthy wheel stops too
  EXPECT_EQ(right.target_velocity(), 0);
  EXPECT_EQ(left.target_velocity(), 0);
  EXPECT_EQ(driver->command(0.3, 0.0), CommandResult::kRefused);
  EXPECT_NE(driver->release(), "");  // still in fault

  left.set_fault_reset_failures(100);  // the fault will not clear
  driver->reset_faults();
  step(40);
  EXPECT_EQ(left.fault_reset_edges(), 3);
  EXPECT_TRUE(driver->state().wheels[0].axis.fault_reset_exhausted);

  left.set_fault_reset_failures(0);
  driver->reset_faults();
  step(5);
  EXPECT_EQ(left.drive_state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(driver->state().stop_reason, StopReason::kDriveFault);  // latched until release()
  ASSERT_EQ(driver->release(), "");
  for (int i = 0; i < 20 && !driver->state().enabled; ++i) step();
  EXPECT_TRUE(driver->state().enabled);
  EXPECT_EQ(driver->command(0.3, 0.0), CommandResult::kAccepted);
}

TEST_F(DriverTest, HeartbeatLossStopsBothWheelsWithTheReason) {
  start_enabled();
  for (int i = 0; i < 50; ++i) {
    driver->command(0.3, 0.0);
    step();
  }
  ASSERT_NE(right.target_velocity(), 0);
  right.set_heartbeat(false);
  for (int i = 0; i < 10; ++i) {
    driver->command(0.3, 0.0);
    step();
  }
  const DriverState s = driver->state();
  EXPECT_EQ(s.stop_reason, StopReason::kHeartbeatLost);
  EXPECT_NE(s.stop_detail.find("node 2"), std::string::npos);
  EXPECT_TRUE(s.wheels[1].node_lost);
  EXPECT_EQ(left.target_velocity(), 0);
  EXPECT_EQ(right.target_velocity(), 0);
  EXPECT_EQ(left.controlwords().back(), protocol::controlword::kQuickStop);
  EXPECT_EQ(s.counters.heartbeat_losses, 1u);
  EXPECT_NE(driver->release(), "");  // still lost
  right.set_heartbeat(true);
  step();
  EXPECT_EQ(driver->release(), "");
  for (int i = 0; i < 20 && !driver->state().enabled; ++i) step();
  EXPECT_TRUE(driver->state().enabled);
}

TEST_F(DriverTest, EstopLatchesUntilRelease) {
  start_enabled();
  for (int i = 0; i < 30; ++i) {
    driver->command(0.3, 0.0);
    step();
  }
  driver->estop();
  bus.flush();
  EXPECT_EQ(left.controlwords().back(), protocol::controlword::kQuickStop);  // at once, not at the next SYNC
  for (int i = 0; i < 100; ++i) {
    EXPECT_EQ(driver->command(0.3, 0.0), CommandResult::kRefused);
    step();
  }
  DriverState s = driver->state();
  EXPECT_TRUE(s.estop_latched);
  EXPECT_EQ(s.stop_reason, StopReason::kEstop);
  EXPECT_EQ(left.drive_state(), DriveState::kQuickStopActive);
  EXPECT_EQ(right.target_velocity(), 0);
  ASSERT_EQ(driver->release(), "");
  for (int i = 0; i < 20 && !driver->state().enabled; ++i) step();
  s = driver->state();
  EXPECT_TRUE(s.enabled);
  EXPECT_FALSE(s.estop_latched);
  EXPECT_EQ(driver->command(0.3, 0.0), CommandResult::kAccepted);
}

TEST_F(DriverTest, WatchdogRampsToZeroAfterHalfASecondWithoutCommands) {
  start_enabled();
  for (int i = 0; i < 150; ++i) {
    driver->command(0.5, 0.0);  // 5 rad/s per wheel
    step();
  }
  ASSERT_NEAR(driver->state().wheels[0].target_radps, 5.0, 1e-9);
  // No more commands: for 0.5 s the target holds, then it ramps down within the decel limit.
  std::vector<double> targets;
  for (int i = 0; i < 200; ++i) {
    step();
    targets.push_back(driver->state().wheels[0].target_radps);
  }
  EXPECT_EQ(targets[45], 5.0);  // 0.46 s after the last command: still driving
  const DriverState s = driver->state();
  EXPECT_TRUE(s.watchdog_tripped);
  EXPECT_EQ(s.stop_reason, StopReason::kNone);  // not latched: a new command drives again
  EXPECT_EQ(s.counters.watchdog_trips, 1u);
  EXPECT_EQ(targets.back(), 0.0);
  EXPECT_EQ(left.target_velocity(), 0);
  for (std::size_t i = 1; i < targets.size(); ++i) {
    EXPECT_LE(targets[i], targets[i - 1]);
    EXPECT_GE((targets[i] - targets[i - 1]) / 0.01, -config.limits.max_decel_radps2 - 1e-6);
  }
  // A ramp, not a jump: several cycles between full speed and zero.
  const auto first_below = std::find_if(targets.begin(), targets.end(), [](double t) { return t < 5.0; });
  const auto first_zero = std::find(targets.begin(), targets.end(), 0.0);
  EXPECT_GT(first_zero - first_below, 5);
  EXPECT_EQ(driver->command(0.1, 0.0), CommandResult::kAccepted);
  EXPECT_FALSE(driver->state().watchdog_tripped);
}

TEST_F(DriverTest, NanInfAndHugeCommandsAreRejectedOrClampedAndCounted) {
  start_enabled();
  for (int i = 0; i < 100; ++i) {
    driver->command(0.5, 0.0);
    step();
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(driver->command(nan, 0.0), CommandResult::kRejected);
  step();
  EXPECT_EQ(driver->state().wheels[0].command_radps, 0.0);  // rejected means stop, not "keep the last"
  EXPECT_EQ(driver->command(0.0, std::numeric_limits<double>::infinity()), CommandResult::kRejected);
  EXPECT_EQ(driver->command(1e9, 0.0), CommandResult::kRejected);
  // 5 m/s = 50 rad/s at the wheel, beyond the 20 rad/s limit: clamped, curvature kept.
  EXPECT_EQ(driver->command(5.0, 1.0), CommandResult::kClamped);
  const DriverState s = driver->state();
  EXPECT_EQ(s.counters.commands_rejected, 3u);
  EXPECT_EQ(s.counters.commands_clamped, 1u);
  EXPECT_NEAR(std::max(std::abs(s.wheels[0].command_radps), std::abs(s.wheels[1].command_radps)), 20.0, 1e-9);
  EXPECT_NEAR(s.commanded.omega_radps / s.commanded.v_mps, 1.0 / 5.0, 1e-9);
  for (int i = 0; i < 300; ++i) {
    driver->command(5.0, 1.0);
    step();
  }
  for (std::int32_t t : left.targets()) EXPECT_LE(std::abs(t), std::lround(20.0 * cps()) + 1);
  for (std::int32_t t : right.targets()) EXPECT_LE(std::abs(t), std::lround(20.0 * cps()) + 1);
}

TEST_F(DriverTest, BusOffStopsAndReleaseWaitsForTheBus) {
  start_enabled();
  for (int i = 0; i < 30; ++i) {
    driver->command(0.3, 0.0);
    step();
  }
  bus.set_bus_off(true);
  step();
  DriverState s = driver->state();
  EXPECT_EQ(s.stop_reason, StopReason::kBusOff);
  EXPECT_EQ(s.wheels[0].target_radps, 0.0);
  EXPECT_EQ(driver->command(0.3, 0.0), CommandResult::kRefused);
  EXPECT_EQ(driver->release(), "bus is off");
  bus.set_bus_off(false);
  step();
  bus.flush();
  EXPECT_EQ(left.target_velocity(), 0);  // the first frames after bus-off say stop
  EXPECT_EQ(left.controlwords().back(), protocol::controlword::kQuickStop);
}

TEST_F(DriverTest, ShortTpdosAndUnknownIdsAreCountedAndIgnored) {
  start_enabled();
  left.set_short_tpdo(true);
  step(3);
  endpoint->send(make_frame(0x1AB, {1, 2}));  // from ourselves: not seen on the virtual bus
  auto other = bus.open("other");
  other->start();
  other->send(make_frame(0x1AB, {1, 2}));
  other->send(make_frame(0x7FF, {}));
  step();
  const DriverState s = driver->state();
  EXPECT_GE(s.counters.short_pdos, 6u);
  EXPECT_EQ(s.counters.unknown_frames, 2u);
  // The left drive's statusword no longer arrives: after the status timeout, stop.
  step(30);
  EXPECT_EQ(driver->state().stop_reason, StopReason::kStatusStale);
}

TEST_F(DriverTest, ANodeThatRebootsWhileRunningStopsAndIsReconfiguredOnRelease) {
  start_enabled();
  left.clear_writes();
  left.power_on();  // boot-up: it reset itself and lost its PDO mapping
  step(2);
  EXPECT_EQ(driver->state().stop_reason, StopReason::kNodeRebooted);
  ASSERT_EQ(driver->release(), "");
  bus.flush();
  EXPECT_GE(left.writes().size(), 29u);  // configured again
  EXPECT_EQ(left.nmt(), protocol::NmtState::kOperational);
  for (int i = 0; i < 20 && !driver->state().enabled; ++i) step();
  EXPECT_TRUE(driver->state().enabled);
}

TEST_F(DriverTest, StopLeavesTheDrivesQuickStoppedAndPreOperational) {
  start_enabled();
  driver->command(0.2, 0.0);
  step(5);
  driver->stop();
  bus.flush();
  EXPECT_EQ(left.target_velocity(), 0);
  EXPECT_EQ(left.controlwords().back(), protocol::controlword::kQuickStop);
  EXPECT_EQ(left.nmt(), protocol::NmtState::kPreOperational);
}

TEST(DriverConfigTest, RejectsBadConfiguration) {
  VirtualBus bus;
  auto ep = bus.open("m");
  DriverConfig c;
  c.right_node = c.left_node;
  EXPECT_THROW(make_canopen_driver(*ep, c), std::invalid_argument);
  c = {};
  c.cia402.mode = 1;
  EXPECT_THROW(make_canopen_driver(*ep, c), std::invalid_argument);
  c = {};
  c.pdo_layout.rpdos.pop_back();  // no target velocity
  EXPECT_THROW(make_canopen_driver(*ep, c), std::invalid_argument);
}

}  // namespace
}  // namespace drive
