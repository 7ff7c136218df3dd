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
  const auto next = [&] {
    const std::uint64_t m = g.add(frame * kPeriod + jitter(frame));
    ++frame;
    return m;
  };
  for (int i = 0; i < 20; ++i) missing += next();
  EXPECT_EQ(missing, 0u);
  frame += 1;  // one lost: reported once the deficit has held for 3 images
  EXPECT_EQ(next(), 0u);
  EXPECT_EQ(next(), 0u);
  EXPECT_EQ(next(), 1u);
  frame += 3;  // three lost
  missing = next();
  frame += 2;  // and two more right after
  for (int i = 0; i < 5; ++i) missing += next();
  EXPECT_EQ(missing, 5u);
  // Half of them lost (a flood), irregularly: counted within 2 % (a third of the spacings are
  // single periods; the +-2 ms jitter moves the period's estimate by a few tenths of a percent).
  missing = 0;
  std::uint64_t lost = 0;
  for (int k = 0; k < 200; ++k) {
    const int skip = (k * 7919) % 3 == 0 ? 0 : ((k * 104729) % 4 == 0 ? 2 : 1);
    lost += static_cast<std::uint64_t>(skip);
    frame += skip;
    missing += next();
  }
  for (int i = 0; i < 3; ++i) missing += next();  // the last gap is reported 2 images later
  EXPECT_GT(lost, 100u);
  EXPECT_NEAR(static_cast<double>(missing), static_cast<double>(lost), 0.02 * static_cast<double>(lost));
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
  missing = g.add(t += 4 * kPeriod);
  for (int i = 0; i < 3; ++i) missing += g.add(t += 2 * kPeriod);
  EXPECT_EQ(missing, 1u);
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

// A publisher that stamps when it writes, held up for 3 periods and then writing the images it
// owes back to back: no image is missing; a real loss afterwards still is.
TEST(StampGapsTest, AStallFollowedByABurstIsNoLoss) {
  StampGaps g;
  std::int64_t t = 0;
  std::uint64_t missing = 0;
  for (int i = 0; i < 20; ++i) missing += g.add(t += kPeriod);
  const std::int64_t due = t;
  missing += g.add(due + 3 * kPeriod + 5'000'000);  // image 1 of 3, 5 ms after the third was due
  missing += g.add(due + 3 * kPeriod + 6'000'000);  // images 2 and 3 right behind it
  missing += g.add(due + 3 * kPeriod + 7'000'000);
  t = due + 3 * kPeriod;
  for (int i = 0; i < 20; ++i) missing += g.add(t += kPeriod);
  EXPECT_EQ(missing, 0u);
  t += kPeriod;  // one lost
  for (int i = 0; i < 5; ++i) missing += g.add(t += kPeriod);
  EXPECT_EQ(missing, 1u);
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
