#include "server/state_bus.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

namespace {

using server::StateBus;
using server::TrajectoryKind;
using namespace std::chrono_literals;

api::TrajectoryPoint point(double x) {
  api::TrajectoryPoint p;
  p.t = api::Time::from_seconds(x);
  p.x = x;
  return p;
}

TEST(StateBusTest, StartsEmptyAtVersionZero) {
  StateBus bus;
  EXPECT_EQ(bus.state().version, 0u);
  EXPECT_EQ(bus.versions(), server::BusVersions{});
  const auto slice = bus.trajectory_since(TrajectoryKind::kEstimated, 0);
  EXPECT_TRUE(slice.points.empty());
  EXPECT_EQ(slice.first_seq, 0u);
  EXPECT_EQ(slice.last_seq, 0u);
  EXPECT_FALSE(slice.truncated);
  EXPECT_EQ(bus.map().version, 0u);
  EXPECT_EQ(bus.map().payload, nullptr);
}

TEST(StateBusTest, PublishStateBumpsTheVersion) {
  StateBus bus;
  api::RobotState s;
  s.pose.x = 1.0;
  EXPECT_EQ(bus.publish_state(s), 1u);
  s.pose.x = 2.0;
  EXPECT_EQ(bus.publish_state(s), 2u);
  const auto latest = bus.state();
  EXPECT_EQ(latest.version, 2u);
  EXPECT_DOUBLE_EQ(latest.value.pose.x, 2.0);
  EXPECT_EQ(bus.versions().state, 2u);
}

TEST(StateBusTest, SinceReturnsOnlyNewerPointsWithAssignedSeqs) {
  StateBus bus;
  for (int i = 1; i <= 5; ++i) {
    auto p = point(i);
    p.seq = 999;  // ignored: the bus numbers the series
    EXPECT_EQ(bus.append_trajectory(TrajectoryKind::kEstimated, p), static_cast<std::uint64_t>(i));
  }
  auto all = bus.trajectory_since(TrajectoryKind::kEstimated, 0);
  ASSERT_EQ(all.points.size(), 5u);
  EXPECT_EQ(all.points.front().seq, 1u);
  EXPECT_EQ(all.points.back().seq, 5u);
  EXPECT_EQ(all.first_seq, 1u);
  EXPECT_EQ(all.last_seq, 5u);
  auto tail = bus.trajectory_since(TrajectoryKind::kEstimated, 3);
  ASSERT_EQ(tail.points.size(), 2u);
  EXPECT_EQ(tail.points[0].seq, 4u);
  EXPECT_DOUBLE_EQ(tail.points[0].x, 4.0);
  EXPECT_TRUE(bus.trajectory_since(TrajectoryKind::kEstimated, 5).points.empty());
  EXPECT_TRUE(bus.trajectory_since(TrajectoryKind::kEstimated, 77).points.empty());
  // Ground truth is its own series.
  EXPECT_TRUE(bus.trajectory_since(TrajectoryKind::kGroundTruth, 0).points.empty());
  EXPECT_EQ(bus.append_trajectory(TrajectoryKind::kGroundTruth, point(0.5)), 1u);
  EXPECT_EQ(bus.versions().trajectory, 5u);
  EXPECT_EQ(bus.versions().ground_truth, 1u);
}

TEST(StateBusTest, MaxPointsPagesThroughTheSeries) {
  StateBus bus;
  for (int i = 0; i < 10; ++i) bus.append_slip({0, api::Time::from_seconds(i), 0.1 * i, i % 2 == 0});
  auto page = bus.slip_since(0, 4);
  ASSERT_EQ(page.points.size(), 4u);
  EXPECT_TRUE(page.more);
  page = bus.slip_since(page.points.back().seq, 4);
  EXPECT_EQ(page.points.front().seq, 5u);
  EXPECT_TRUE(page.more);
  page = bus.slip_since(page.points.back().seq, 4);
  ASSERT_EQ(page.points.size(), 2u);
  EXPECT_FALSE(page.more);
  EXPECT_EQ(page.points.back().seq, 10u);
  EXPECT_TRUE(page.points.back().slipping == false);
}

TEST(StateBusTest, CapKeepsTheLastPointsAndReportsTheGap) {
  StateBus bus({.trajectory_capacity = 3, .slip_capacity = 2});
  for (int i = 1; i <= 10; ++i) bus.append_trajectory(TrajectoryKind::kEstimated, point(i));
  auto s = bus.trajectory_since(TrajectoryKind::kEstimated, 0);
  ASSERT_EQ(s.points.size(), 3u);
  EXPECT_EQ(s.first_seq, 8u);
  EXPECT_EQ(s.last_seq, 10u);
  EXPECT_TRUE(s.truncated);
  EXPECT_EQ(s.points[0].seq, 8u);
  EXPECT_DOUBLE_EQ(s.points[0].x, 8.0);
  s = bus.trajectory_since(TrajectoryKind::kEstimated, 7);  // has everything up to 7: no gap
  EXPECT_FALSE(s.truncated);
  EXPECT_EQ(s.points.size(), 3u);
  s = bus.trajectory_since(TrajectoryKind::kEstimated, 6);  // 7 was dropped
  EXPECT_TRUE(s.truncated);
  for (int i = 0; i < 5; ++i) bus.append_slip({});
  EXPECT_EQ(bus.slip_since(0).points.size(), 2u);
  EXPECT_EQ(bus.slip_since(0).first_seq, 4u);
}

TEST(StateBusTest, RewriteReplacesRetainedPointsBySeqAndBumpsTheRevision) {
  StateBus bus({.trajectory_capacity = 4, .slip_capacity = 2});
  for (int i = 1; i <= 6; ++i) bus.append_trajectory(TrajectoryKind::kEstimated, point(i));  // keeps seqs 3..6
  EXPECT_EQ(bus.trajectory_since(TrajectoryKind::kEstimated, 0).revision, 0u);
  std::vector<api::TrajectoryPoint> fix;
  for (std::uint64_t seq : {2u, 4u, 6u, 9u}) {  // 2 was dropped, 9 never came: ignored
    api::TrajectoryPoint p = point(100.0 + static_cast<double>(seq));
    p.seq = seq;
    p.yaw = 0.5;
    fix.push_back(p);
  }
  EXPECT_EQ(bus.rewrite_trajectory(TrajectoryKind::kEstimated, fix), 1u);
  const auto s = bus.trajectory_since(TrajectoryKind::kEstimated, 0);
  EXPECT_EQ(s.revision, 1u);
  ASSERT_EQ(s.points.size(), 4u);
  EXPECT_EQ(s.last_seq, 6u);  // nothing appended
  EXPECT_DOUBLE_EQ(s.points[0].x, 3.0);  // seq 3: untouched
  EXPECT_DOUBLE_EQ(s.points[1].x, 104.0);
  EXPECT_DOUBLE_EQ(s.points[1].yaw, 0.5);
  EXPECT_EQ(s.points[1].seq, 4u);
  EXPECT_DOUBLE_EQ(s.points[2].x, 5.0);
  EXPECT_DOUBLE_EQ(s.points[3].x, 106.0);
  EXPECT_EQ(bus.versions().trajectory_revision, 1u);
  // The ground truth has its own revision; the versions carry the estimated one.
  EXPECT_EQ(bus.rewrite_trajectory(TrajectoryKind::kGroundTruth, {}), 1u);
  EXPECT_EQ(bus.versions().trajectory_revision, 1u);
  EXPECT_EQ(bus.rewrite_trajectory(TrajectoryKind::kEstimated, {}), 2u);  // a rewrite always tells
  EXPECT_EQ(bus.versions().trajectory_revision, 2u);
}

TEST(StateBusTest, LoopEventsAreASeriesAndWakeListeners) {
  StateBus bus({.loop_event_capacity = 2});
  std::atomic<int> calls{0};
  auto sub = bus.subscribe([&](const server::BusVersions&) { ++calls; });
  api::LoopEvent e;
  e.inliers = 40;
  EXPECT_EQ(bus.append_loop_event(e), 1u);
  e.kind = api::LoopEvent::Kind::kRelocalization;
  bus.append_loop_event(e);
  bus.append_loop_event(e);
  EXPECT_EQ(calls.load(), 3);
  EXPECT_EQ(bus.versions().loop_events, 3u);
  const auto s = bus.loop_events_since(1);
  ASSERT_EQ(s.points.size(), 2u);
  EXPECT_EQ(s.points[0].seq, 2u);
  EXPECT_EQ(s.points[0].kind, api::LoopEvent::Kind::kRelocalization);
  EXPECT_EQ(s.points[0].inliers, 40);
  EXPECT_TRUE(bus.loop_events_since(0).truncated);  // capacity 2: the first is gone
}

TEST(StateBusTest, MapVersionAndPayload) {
  StateBus bus;
  EXPECT_EQ(bus.publish_map(std::make_shared<const std::string>("grid-1")), 1u);
  EXPECT_EQ(bus.publish_map(std::make_shared<const std::string>("grid-2")), 2u);
  const auto m = bus.map();
  EXPECT_EQ(m.version, 2u);
  ASSERT_NE(m.payload, nullptr);
  EXPECT_EQ(*m.payload, "grid-2");
}

TEST(StateBusTest, WaitForChangeWakesOnPublishAndTimesOut) {
  StateBus bus;
  const auto seen = bus.versions();
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(bus.wait_for_change(seen, 20ms), seen);
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 20ms);

  std::thread writer([&] {
    std::this_thread::sleep_for(10ms);
    bus.append_slip({});
  });
  const auto v = bus.wait_for_change(seen, 10s);
  writer.join();
  EXPECT_EQ(v.slip, 1u);
}

TEST(StateBusTest, CloseWakesWaiters) {
  StateBus bus;
  std::thread closer([&] {
    std::this_thread::sleep_for(10ms);
    bus.close();
  });
  const auto v = bus.wait_for_change(bus.versions(), 10s);
  closer.join();
  EXPECT_TRUE(v.closed);
  EXPECT_TRUE(bus.wait_for_change(v, 10s).closed);  // returns at once
}

TEST(StateBusTest, ListenersAreCalledOutsideTheLockUntilUnsubscribed) {
  StateBus bus;
  std::vector<server::BusVersions> seen;
  auto sub = bus.subscribe([&](const server::BusVersions& v) {
    seen.push_back(v);
    // Reading the bus from a listener must not deadlock: no bus lock is held here.
    EXPECT_EQ(bus.versions().state, v.state);
  });
  bus.publish_state({});
  bus.append_trajectory(TrajectoryKind::kEstimated, point(1));
  bus.publish_map(nullptr);
  ASSERT_EQ(seen.size(), 3u);
  EXPECT_EQ(seen[0].state, 1u);
  EXPECT_EQ(seen[1].trajectory, 1u);
  EXPECT_EQ(seen[2].map, 1u);
  sub.reset();
  EXPECT_FALSE(sub.active());
  bus.publish_state({});
  EXPECT_EQ(seen.size(), 3u);
}

TEST(StateBusTest, ListenerMayDropItsOwnSubscription) {
  StateBus bus;
  int calls = 0;
  StateBus::Subscription sub;
  sub = bus.subscribe([&](const server::BusVersions&) {
    ++calls;
    sub.reset();
  });
  bus.publish_state({});
  bus.publish_state({});
  EXPECT_EQ(calls, 1);
}

TEST(StateBusTest, ConcurrentWritersAndReadersSeeConsistentSeries) {
  constexpr int kWriters = 3;
  constexpr int kPointsPerWriter = 5000;
  StateBus bus({.trajectory_capacity = 20000, .slip_capacity = 20000});  // > all points written
  std::atomic<int> notifications{0};
  auto sub = bus.subscribe([&](const server::BusVersions&) { notifications.fetch_add(1); });
  std::atomic<bool> done{false};
  std::atomic<bool> reader_ok{true};

  // Readers follow the series incrementally, as a WebSocket session would.
  auto reader = [&] {
    std::uint64_t last = 0;
    std::uint64_t state_version = 0;
    while (true) {
      const bool finished = done.load();
      const auto slice = bus.trajectory_since(TrajectoryKind::kEstimated, last);
      for (const auto& p : slice.points) {
        if (p.seq != last + 1) reader_ok = false;  // no gaps, no repeats, in order
        last = p.seq;
      }
      const auto s = bus.state();
      if (s.version < state_version) reader_ok = false;  // versions never go back
      state_version = s.version;
      if (finished && last == static_cast<std::uint64_t>(kWriters * kPointsPerWriter)) break;
      if (finished && slice.points.empty()) {
        reader_ok = false;
        break;
      }
      bus.wait_for_change(bus.versions(), 1ms);
    }
  };

  std::vector<std::thread> threads;
  for (int r = 0; r < 2; ++r) threads.emplace_back(reader);
  std::vector<std::thread> writers;
  for (int w = 0; w < kWriters; ++w) {
    writers.emplace_back([&, w] {
      for (int i = 0; i < kPointsPerWriter; ++i) {
        bus.append_trajectory(TrajectoryKind::kEstimated, point(w * kPointsPerWriter + i));
        if (i % 10 == 0) bus.publish_state({});
      }
    });
  }
  for (auto& t : writers) t.join();
  done = true;
  for (auto& t : threads) t.join();
  EXPECT_TRUE(reader_ok.load());
  EXPECT_EQ(bus.versions().trajectory, static_cast<std::uint64_t>(kWriters * kPointsPerWriter));
  EXPECT_EQ(bus.versions().state, static_cast<std::uint64_t>(kWriters * kPointsPerWriter / 10));
  EXPECT_EQ(notifications.load(), kWriters * kPointsPerWriter + kWriters * kPointsPerWriter / 10);
}

TEST(StateBusTest, UnsubscribeWaitsForARunningListener) {
  StateBus bus;
  std::atomic<bool> in_listener{false};
  std::atomic<bool> listener_done{false};
  auto sub = bus.subscribe([&](const server::BusVersions&) {
    in_listener = true;
    std::this_thread::sleep_for(30ms);
    listener_done = true;
  });
  std::thread writer([&] { bus.publish_state({}); });
  while (!in_listener) std::this_thread::yield();
  sub.reset();  // must not return while the listener still runs
  EXPECT_TRUE(listener_done.load());
  writer.join();
}

}  // namespace
