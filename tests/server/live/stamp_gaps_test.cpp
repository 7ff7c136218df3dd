// StampGaps: images missing from a stream, counted from the gaps in its stamps.

#include <gtest/gtest.h>

#include <cstdint>

#include "server/live/stamp_gaps.hpp"

namespace server::live {
namespace {

constexpr std::int64_t kPeriod = 33'333'333;  // 30 Hz
// A camera's jitter: +-2 ms, deterministic.
std::int64_t jitter(int i) { return ((i * 7919) % 5 - 2) * 1'000'000; }

TEST(StampGapsTest, ARegularStreamMissesNothing) {
  StampGaps g;
  std::uint64_t missing = 0;
  for (int i = 0; i < 100; ++i) missing += g.add(1'000'000'000 + i * kPeriod + jitter(i));
  EXPECT_EQ(missing, 0u);
  EXPECT_NEAR(static_cast<double>(g.period_ns()), static_cast<double>(kPeriod), 2e6);
}

TEST(StampGapsTest, GapsCountTheImagesBetween) {
  StampGaps g;
  std::uint64_t missing = 0;
  int frame = 0;
  for (; frame < 20; ++frame) missing += g.add(frame * kPeriod + jitter(frame));
  EXPECT_EQ(missing, 0u);
  frame += 1;  // one lost: reported with the next image
  EXPECT_EQ(g.add(frame * kPeriod + jitter(frame)), 0u);
  ++frame;
  EXPECT_EQ(g.add(frame * kPeriod + jitter(frame)), 1u);
  ++frame;
  frame += 3;  // three lost
  EXPECT_EQ(g.add(frame * kPeriod + jitter(frame)), 0u);
  ++frame;
  frame += 2;  // and two more right after
  EXPECT_EQ(g.add(frame * kPeriod + jitter(frame)), 5u);
  ++frame;
  EXPECT_EQ(g.add(frame * kPeriod + jitter(frame)), 0u);
  ++frame;
  // Half of them lost (a flood), irregularly: every one counted (a third of the spacings are
  // single periods).
  std::uint64_t lost = 0;
  for (int k = 0; k < 200; ++k) {
    const int skip = (k * 7919) % 3 == 0 ? 0 : ((k * 104729) % 4 == 0 ? 2 : 1);
    lost += static_cast<std::uint64_t>(skip);
    frame += skip;
    missing += g.add(frame * kPeriod + jitter(frame));
    ++frame;
  }
  missing += g.add(frame * kPeriod + jitter(frame));  // the last gap is reported with the next image
  EXPECT_GT(lost, 100u);
  EXPECT_EQ(missing, lost);
}

TEST(StampGapsTest, NothingIsCountedBeforeThePeriodIsKnown) {
  StampGaps g;
  EXPECT_EQ(g.add(0), 0u);
  EXPECT_EQ(g.add(kPeriod), 0u);
  EXPECT_EQ(g.add(5 * kPeriod), 0u);  // the second spacing: the period is not known yet
  EXPECT_EQ(g.period_ns(), 0);
}

TEST(StampGapsTest, AStoppedStreamIsNotLostImagesAndItsNewRateIsLearnt) {
  StampGaps g({0.5, 8});
  std::int64_t t = 0;
  for (int i = 0; i < 20; ++i) g.add(t += kPeriod);
  EXPECT_EQ(g.add(t += 2'000'000'000), 0u);  // 2 s pause: stopped, not 59 lost images
  // The camera comes back at 15 Hz: the period is learnt anew.
  std::uint64_t missing = 0;
  for (int i = 0; i < 40; ++i) missing += g.add(t += 2 * kPeriod);
  EXPECT_EQ(missing, 0u);
  EXPECT_NEAR(static_cast<double>(g.period_ns()), 2.0 * kPeriod, 1e6);
  EXPECT_EQ(g.add(t += 2 * kPeriod), 0u);
  EXPECT_EQ(g.add(t += 4 * kPeriod), 0u);
  EXPECT_EQ(g.add(t += 2 * kPeriod), 1u);
}

// A publisher that stamps when it writes, late once and on time again (the next image early):
// no image is missing.
TEST(StampGapsTest, ALateImageFollowedByAnEarlyOneIsNoLoss) {
  StampGaps g;
  std::int64_t t = 0;
  std::uint64_t missing = 0;
  for (int i = 0; i < 20; ++i) missing += g.add(t += kPeriod);
  missing += g.add(t + kPeriod + 22'000'000);  // 1.66 periods late
  missing += g.add(t += 2 * kPeriod);          // on schedule: 0.34 periods after it
  for (int i = 0; i < 5; ++i) missing += g.add(t += kPeriod);
  EXPECT_EQ(missing, 0u);
}

TEST(StampGapsTest, RepeatedOrOlderStampsAreNotGaps) {
  StampGaps g;
  std::int64_t t = 0;
  for (int i = 0; i < 20; ++i) g.add(t += kPeriod);
  EXPECT_EQ(g.add(t), 0u);
  EXPECT_EQ(g.add(t - kPeriod), 0u);
}

}  // namespace
}  // namespace server::live
