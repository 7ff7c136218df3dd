#include "server/command_arbiter.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <thread>
#include <vector>

namespace {

using api::CommandSource;
using server::ArbiterDecision;
using server::ArbiterOptions;
using server::CommandArbiter;

// A clock the test moves by hand, and a sink that records every hand-off.
struct Harness {
  explicit Harness(ArbiterOptions options = {})
      : arbiter(options, [this](const ArbiterDecision& d) { sent.push_back(d); }, [this] { return now; }) {}

  void advance(double seconds) { now = now + seconds; }

  api::Time now = api::Time::from_seconds(1.0);
  std::vector<ArbiterDecision> sent;
  CommandArbiter arbiter;
};

TEST(CommandArbiterTest, NothingGivesZeroFromNone) {
  Harness h;
  const auto d = h.arbiter.tick();
  EXPECT_EQ(d.source, CommandSource::kNone);
  EXPECT_EQ(d.linear_mps, 0.0);
  EXPECT_EQ(d.angular_radps, 0.0);
  ASSERT_EQ(h.sent.size(), 1u);
  EXPECT_EQ(h.sent[0].seq, 1u);
  EXPECT_EQ(h.sent[0].t, h.now);
}

TEST(CommandArbiterTest, TeleopIsHandedOffImmediately) {
  Harness h;
  const auto d = h.arbiter.teleop({0.5, -0.3});
  ASSERT_EQ(h.sent.size(), 1u);  // no tick needed
  EXPECT_EQ(h.sent[0].source, CommandSource::kTeleop);
  EXPECT_DOUBLE_EQ(h.sent[0].linear_mps, 0.5);
  EXPECT_DOUBLE_EQ(h.sent[0].angular_radps, -0.3);
  EXPECT_EQ(d.seq, h.sent[0].seq);
  EXPECT_EQ(h.arbiter.counters().teleop_messages, 1u);
  EXPECT_EQ(h.arbiter.counters().handoffs, 1u);
}

TEST(CommandArbiterTest, DeadmanExpiresTeleopAfterHalfASecond) {
  Harness h;
  h.arbiter.teleop({0.5, 0.0});
  h.advance(0.49);
  EXPECT_EQ(h.arbiter.tick().source, CommandSource::kTeleop);
  h.advance(0.01);  // exactly 0.5 s after the last message
  const auto d = h.arbiter.tick();
  EXPECT_EQ(d.source, CommandSource::kNone);
  EXPECT_EQ(d.linear_mps, 0.0);
  EXPECT_EQ(h.arbiter.counters().deadman_expiries, 1u);
  h.advance(1.0);
  h.arbiter.tick();
  EXPECT_EQ(h.arbiter.counters().deadman_expiries, 1u);  // counted once per expiry
}

TEST(CommandArbiterTest, EachTeleopMessageRestartsTheDeadman) {
  Harness h;
  for (int i = 0; i < 10; ++i) {
    h.arbiter.teleop({0.2, 0.0});
    h.advance(0.3);
    EXPECT_EQ(h.arbiter.tick().source, CommandSource::kTeleop) << i;
  }
}

TEST(CommandArbiterTest, DeadmanIsConfigurable) {
  Harness h({.teleop_deadman_s = 0.1});
  h.arbiter.teleop({0.2, 0.0});
  h.advance(0.09);
  EXPECT_EQ(h.arbiter.tick().source, CommandSource::kTeleop);
  h.advance(0.02);
  EXPECT_EQ(h.arbiter.tick().source, CommandSource::kNone);
}

TEST(CommandArbiterTest, TeleopOverridesGoalAndGoalResumesAfterTheDeadman) {
  Harness h;
  h.arbiter.suggest_goal(0.3, 0.1);
  EXPECT_EQ(h.arbiter.tick().source, CommandSource::kGoal);
  EXPECT_DOUBLE_EQ(h.sent.back().linear_mps, 0.3);

  h.arbiter.teleop({-0.2, 0.0});
  EXPECT_EQ(h.sent.back().source, CommandSource::kTeleop);
  EXPECT_DOUBLE_EQ(h.sent.back().linear_mps, -0.2);
  h.advance(0.1);
  h.arbiter.suggest_goal(0.3, 0.1);  // nav keeps suggesting
  EXPECT_EQ(h.arbiter.tick().source, CommandSource::kTeleop);

  h.advance(0.45);  // teleop 0.55 s old, goal 0.45 s old
  h.arbiter.suggest_goal(0.35, 0.0);
  const auto d = h.arbiter.tick();
  EXPECT_EQ(d.source, CommandSource::kGoal);
  EXPECT_DOUBLE_EQ(d.linear_mps, 0.35);
}

TEST(CommandArbiterTest, StaleOrClearedGoalSuggestionsStopTheRobot) {
  Harness h;
  h.arbiter.suggest_goal(0.3, 0.0);
  h.advance(0.5);
  EXPECT_EQ(h.arbiter.tick().source, CommandSource::kNone);
  h.arbiter.suggest_goal(0.3, 0.0);
  h.arbiter.clear_goal();
  EXPECT_EQ(h.arbiter.tick().source, CommandSource::kNone);
}

TEST(CommandArbiterTest, LimitsClampAndCount) {
  Harness h({.max_linear_mps = 1.0, .max_angular_radps = 2.0});
  auto d = h.arbiter.teleop({3.0, -4.0});
  EXPECT_DOUBLE_EQ(d.linear_mps, 1.0);
  EXPECT_DOUBLE_EQ(d.angular_radps, -2.0);
  EXPECT_TRUE(d.clamped);
  d = h.arbiter.teleop({0.5, 1.0});
  EXPECT_FALSE(d.clamped);
  EXPECT_DOUBLE_EQ(d.linear_mps, 0.5);
  h.advance(1.0);
  h.arbiter.suggest_goal(-1.5, 0.0);
  d = h.arbiter.tick();
  EXPECT_EQ(d.source, CommandSource::kGoal);
  EXPECT_DOUBLE_EQ(d.linear_mps, -1.0);
  EXPECT_TRUE(d.clamped);
  EXPECT_EQ(h.arbiter.counters().clamped, 2u);
}

TEST(CommandArbiterTest, NonFiniteInputsAreDroppedAndCounted) {
  Harness h;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  h.arbiter.teleop({nan, 0.0});
  h.arbiter.suggest_goal(0.0, std::numeric_limits<double>::infinity());
  EXPECT_TRUE(h.sent.empty());
  EXPECT_EQ(h.arbiter.counters().rejected_non_finite, 2u);
  const auto d = h.arbiter.tick();
  EXPECT_EQ(d.source, CommandSource::kNone);
  EXPECT_TRUE(std::isfinite(d.linear_mps));
}

TEST(CommandArbiterTest, EstopBeatsEverythingAndLatchesUntilRelease) {
  Harness h;
  h.arbiter.teleop({0.5, 0.0});
  h.arbiter.suggest_goal(0.3, 0.0);
  const auto d = h.arbiter.estop();
  EXPECT_EQ(d.source, CommandSource::kEstop);
  EXPECT_EQ(h.sent.back().source, CommandSource::kEstop);  // immediate
  EXPECT_EQ(h.sent.back().linear_mps, 0.0);
  EXPECT_TRUE(h.arbiter.estopped());

  h.arbiter.teleop({0.5, 0.0});
  h.arbiter.suggest_goal(0.3, 0.0);
  h.advance(10.0);
  EXPECT_EQ(h.arbiter.tick().source, CommandSource::kEstop);  // still latched, long after
  EXPECT_EQ(h.sent.back().linear_mps, 0.0);
  EXPECT_EQ(h.arbiter.counters().ignored_during_estop, 2u);
  h.arbiter.estop();
  EXPECT_EQ(h.arbiter.counters().estops, 1u);  // idempotent

  h.arbiter.release();
  EXPECT_FALSE(h.arbiter.estopped());
  EXPECT_EQ(h.arbiter.counters().releases, 1u);
  // Nothing from before the e-stop comes back by itself.
  EXPECT_EQ(h.arbiter.tick().source, CommandSource::kNone);
  h.arbiter.teleop({0.2, 0.0});
  EXPECT_EQ(h.sent.back().source, CommandSource::kTeleop);
}

TEST(CommandArbiterTest, LastReportsTheLatestDecisionForTheState) {
  Harness h;
  EXPECT_EQ(h.arbiter.last().seq, 0u);
  h.arbiter.teleop({0.1, 0.0});
  EXPECT_EQ(h.arbiter.last().source, CommandSource::kTeleop);
  h.arbiter.estop();
  EXPECT_EQ(h.arbiter.last().source, CommandSource::kEstop);
}

TEST(CommandArbiterTest, RejectsBadOptions) {
  auto sink = [](const ArbiterDecision&) {};
  auto clock = [] { return api::Time{}; };
  EXPECT_THROW(CommandArbiter({.teleop_deadman_s = 0.0}, sink, clock), std::invalid_argument);
  EXPECT_THROW(CommandArbiter({.max_linear_mps = -1.0}, sink, clock), std::invalid_argument);
  EXPECT_THROW(CommandArbiter({}, nullptr, clock), std::invalid_argument);
}

TEST(CommandArbiterTest, ConcurrentInputsReachTheSinkInOrderOneAtATime) {
  std::mutex clock_mutex;
  std::int64_t ticks = 0;
  std::atomic<int> in_sink{0};
  std::atomic<bool> overlap{false};
  std::uint64_t last_seq = 0;  // only touched inside the sink
  bool ordered = true;
  CommandArbiter arbiter(
      {},
      [&](const ArbiterDecision& d) {
        if (in_sink.fetch_add(1) != 0) overlap = true;
        if (d.seq <= last_seq) ordered = false;
        last_seq = d.seq;
        in_sink.fetch_sub(1);
      },
      [&] {
        std::lock_guard lock(clock_mutex);
        return api::Time::from_ns(++ticks * 1000);
      });
  std::vector<std::thread> threads;
  threads.emplace_back([&] {
    for (int i = 0; i < 3000; ++i) arbiter.teleop({0.1, 0.0});
  });
  threads.emplace_back([&] {
    for (int i = 0; i < 3000; ++i) arbiter.tick();
  });
  threads.emplace_back([&] {
    for (int i = 0; i < 300; ++i) {
      arbiter.estop();
      arbiter.release();
    }
  });
  for (auto& t : threads) t.join();
  EXPECT_FALSE(overlap.load());
  EXPECT_TRUE(ordered);
  EXPECT_GT(arbiter.counters().handoffs, 0u);
}

}  // namespace
