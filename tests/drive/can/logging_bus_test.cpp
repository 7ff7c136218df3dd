#include "drive/can/candump_log.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <sstream>

#include "drive/can/virtual_bus.hpp"
#include "frame_collector.hpp"

namespace drive {
namespace {

using testing::FrameCollector;

/// A clock that steps 1 ms per reading from 100 s: distinct, predictable stamps.
Clock stepping_clock() {
  auto ticks = std::make_shared<std::atomic<std::int64_t>>(0);
  return [ticks] { return api::Time::from_ns(100'000'000'000 + 1'000'000 * ticks->fetch_add(1)); };
}

TEST(LoggingBusTest, LogsBothDirectionsInTheOrderTheyHappened) {
  VirtualBus bus(stepping_clock());
  std::stringstream text;
  auto log = std::make_shared<CandumpLog>(text);
  LoggingBusOptions options;
  options.interface = "can0";
  options.clock = stepping_clock();
  LoggingBus master(bus.open("master"), log, options);
  auto node = bus.open("node");
  // The node answers every SDO request at once, from the dispatcher thread.
  node->set_handlers([&](const can_frame& f, api::Time) { node->send(make_frame(0x581, {0x60, f.data[1]})); },
                     nullptr);
  FrameCollector at_master;
  at_master.attach(master);
  ASSERT_FALSE(master.start());
  ASSERT_FALSE(node->start());
  for (std::uint8_t i = 0; i < 3; ++i) ASSERT_FALSE(master.send(make_frame(0x601, {0x40, i})));
  ASSERT_TRUE(at_master.wait_frames(3));
  bus.flush();
  master.stop();

  const auto records = read_candump(text);
  ASSERT_EQ(records.size(), 6u) << text.str();
  // Every request before its answer; the master's handler still saw the answers.
  int requests = 0, answers = 0;
  for (const auto& r : records) {
    EXPECT_EQ(r.interface, "can0");
    if (r.frame.can_id == 0x601) {
      EXPECT_EQ(r.frame.data[1], requests) << text.str();
      ++requests;
    } else {
      ASSERT_EQ(r.frame.can_id, 0x581u);
      EXPECT_LT(r.frame.data[1], requests) << "answer logged before its request:\n" << text.str();
      ++answers;
    }
  }
  EXPECT_EQ(requests, 3);
  EXPECT_EQ(answers, 3);
  EXPECT_EQ(at_master.frames().size(), 3u);
  EXPECT_EQ(master.stats().tx_frames, 3u);
  EXPECT_EQ(master.name(), "virtual:master");
}

TEST(LoggingBusTest, FailedSendsAreNotLoggedAndDirectionsCanBeTurnedOff) {
  VirtualBus bus;
  std::stringstream text;
  auto log = std::make_shared<CandumpLog>(text);
  LoggingBusOptions options;
  options.log_rx = false;
  LoggingBus a(bus.open("a"), log, options);
  auto b = bus.open("b");
  FrameCollector at_a;
  at_a.attach(a);
  ASSERT_FALSE(a.start());
  ASSERT_FALSE(b->start());
  ASSERT_FALSE(b->send(make_frame(0x181, {1})));  // received by a, not logged
  ASSERT_TRUE(at_a.wait_frames(1));
  bus.set_bus_off(true);
  EXPECT_TRUE(a.send(make_frame(0x201, {2})));  // fails: not on the wire, not in the log
  bus.set_bus_off(false);
  ASSERT_FALSE(a.send(make_frame(0x202, {3})));
  bus.flush();
  const auto records = read_candump(text);
  ASSERT_EQ(records.size(), 1u) << text.str();
  EXPECT_EQ(records[0].frame.can_id, 0x202u);
  EXPECT_EQ(records[0].interface, "virtual_a");  // the bus's name made a valid interface name
}

}  // namespace
}  // namespace drive
