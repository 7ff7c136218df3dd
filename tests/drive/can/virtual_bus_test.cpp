#include "drive/can/virtual_bus.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <vector>

namespace drive {
namespace {

TEST(VirtualBusTest, OthersReceiveInOrderTheSenderDoesNot) {
  VirtualBus bus;
  auto a = bus.open("a"), b = bus.open("b"), c = bus.open("c");
  std::mutex m;
  std::vector<std::uint32_t> at_a, at_b, at_c;
  auto rec = [&](std::vector<std::uint32_t>& v) {
    return [&](const can_frame& f, api::Time) {
      std::lock_guard<std::mutex> lock(m);
      v.push_back(f.can_id);
    };
  };
  a->set_handlers(rec(at_a), nullptr);
  b->set_handlers(rec(at_b), nullptr);
  c->set_handlers(rec(at_c), nullptr);
  for (auto* e : {a.get(), b.get(), c.get()}) ASSERT_FALSE(e->start());
  for (std::uint32_t id = 1; id <= 50; ++id) ASSERT_FALSE(a->send(make_frame(id, {1, 2})));
  bus.flush();
  EXPECT_TRUE(at_a.empty());
  ASSERT_EQ(at_b.size(), 50u);
  for (std::uint32_t id = 1; id <= 50; ++id) EXPECT_EQ(at_b[id - 1], id);
  EXPECT_EQ(at_b, at_c);
  EXPECT_EQ(a->stats().tx_frames, 50u);
  EXPECT_EQ(b->stats().rx_frames, 50u);
}

TEST(VirtualBusTest, AHandlerMaySendAnAnswer) {
  VirtualBus bus;
  auto master = bus.open("master"), node = bus.open("node");
  std::atomic<int> answers{0};
  node->set_handlers([&](const can_frame& f, api::Time) { node->send(make_frame(f.can_id + 1, {})); }, nullptr);
  master->set_handlers([&](const can_frame&, api::Time) { ++answers; }, nullptr);
  master->start();
  node->start();
  for (int i = 0; i < 10; ++i) master->send(make_frame(0x600, {0x40}));
  bus.flush();
  EXPECT_EQ(answers.load(), 10);
}

TEST(VirtualBusTest, BusOffFailsSendsAndTellsEveryone) {
  VirtualBus bus;
  auto a = bus.open("a");
  std::atomic<int> events{0};
  a->set_handlers(nullptr, [&](const BusEvent& e) {
    if (e.kind == BusEvent::Kind::kBusOff) ++events;
  });
  a->start();
  bus.set_bus_off(true);
  EXPECT_TRUE(a->send(make_frame(1, {})));
  EXPECT_EQ(events.load(), 1);
  EXPECT_TRUE(a->stats().bus_off);
  EXPECT_EQ(a->stats().tx_errors, 1u);
  bus.set_bus_off(false);
  EXPECT_FALSE(a->send(make_frame(1, {})));
}

TEST(VirtualBusTest, DroppedFramesAreCountedLost) {
  VirtualBus bus;
  auto a = bus.open("a"), b = bus.open("b");
  std::atomic<int> got{0};
  b->set_handlers([&](const can_frame&, api::Time) { ++got; }, nullptr);
  a->start();
  b->start();
  bus.set_drop_filter([](const can_frame& f) { return f.can_id == 0x181; });
  a->send(make_frame(0x181, {}));
  a->send(make_frame(0x182, {}));
  bus.flush();
  EXPECT_EQ(got.load(), 1);
  EXPECT_EQ(b->stats().lost, 1u);
}

TEST(VirtualBusTest, NoHandlerRunsAfterStop) {
  VirtualBus bus;
  auto a = bus.open("a"), b = bus.open("b");
  std::atomic<int> got{0};
  b->set_handlers([&](const can_frame&, api::Time) { ++got; }, nullptr);
  a->start();
  b->start();
  b->stop();
  a->send(make_frame(1, {}));
  bus.flush();
  EXPECT_EQ(got.load(), 0);
}

TEST(CanFrameTest, MakeAndPrint) {
  const can_frame f = make_frame(0x181, {0x27, 0x06, 0x03});
  EXPECT_EQ(f.can_dlc, 3);
  EXPECT_EQ(to_string(f), "0x181 [3] 27 06 03");
}

}  // namespace
}  // namespace drive
