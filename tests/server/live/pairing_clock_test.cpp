// Stamp pairing of color and depth (FramePairer), the source clock onto robotd's (ClockMapper)
// and the health figures (Health).

#include <gtest/gtest.h>

#include <vector>

#include "server/live/clock_mapper.hpp"
#include "server/live/frame_pairer.hpp"
#include "server/live/health.hpp"

namespace server::live {
namespace {

api::Time ms(std::int64_t v) { return api::Time::from_ns(v * 1'000'000); }

api::Image img(int tag) {
  api::Image i;
  i.width = 1;
  i.height = 1;
  i.format = api::PixelFormat::kMono8;
  i.step = 1;
  i.data = std::make_shared<const std::vector<std::uint8_t>>(1, static_cast<std::uint8_t>(tag));
  return i;
}
int tag(const api::Image& i) { return (*i.data)[0]; }

struct Drops {
  int color = 0, depth = 0;
  std::function<void(bool)> fn() {
    return [this](bool c) { ++(c ? color : depth); };
  }
};

TEST(FramePairerTest, EqualStampsPairInEitherOrder) {
  Drops d;
  FramePairer p({0.015, 4, true}, d.fn());
  EXPECT_FALSE(p.add_color(ms(100), img(1)));
  auto f = p.add_depth(ms(100), img(2));
  ASSERT_TRUE(f);
  EXPECT_EQ(f->t, ms(100));
  EXPECT_EQ(tag(f->color), 1);
  EXPECT_EQ(tag(f->depth), 2);
  EXPECT_FALSE(p.add_depth(ms(133), img(3)));
  f = p.add_color(ms(133), img(4));
  ASSERT_TRUE(f);
  EXPECT_EQ(f->t, ms(133));  // the color's stamp
  EXPECT_EQ(tag(f->depth), 3);
  EXPECT_EQ(d.color + d.depth, 0);
}

TEST(FramePairerTest, WithinTheToleranceTheNearestPairsBeyondItNothing) {
  Drops d;
  FramePairer p({0.015, 4, true}, d.fn());
  EXPECT_FALSE(p.add_depth(ms(90), img(1)));
  EXPECT_FALSE(p.add_depth(ms(98), img(2)));  // nearer to 100
  auto f = p.add_color(ms(100), img(3));
  ASSERT_TRUE(f);
  EXPECT_EQ(tag(f->depth), 2);
  EXPECT_EQ(d.depth, 1);  // 90 lost its chance: the depth stream is past it
  // 20 ms apart at a 15 ms tolerance: no frame; the color is dropped once depth moves past it.
  EXPECT_FALSE(p.add_color(ms(200), img(4)));
  EXPECT_FALSE(p.add_depth(ms(220), img(5)));
  EXPECT_EQ(d.color, 1);
  EXPECT_EQ(p.pending_color(), 0u);
  EXPECT_EQ(p.pending_depth(), 1u);
}

TEST(FramePairerTest, AMissingStreamIsBoundedAndCounted) {
  Drops d;
  FramePairer p({0.015, 4, true}, d.fn());
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(p.add_color(ms(33 * i), img(i)));
  EXPECT_EQ(p.pending_color(), 4u);
  EXPECT_EQ(d.color, 6);
}

TEST(FramePairerTest, WithoutDepthEveryColorIsAFrame) {
  Drops d;
  FramePairer p({0.015, 4, false}, d.fn());
  auto f = p.add_color(ms(5), img(1));
  ASSERT_TRUE(f);
  EXPECT_TRUE(f->depth.empty());
  EXPECT_FALSE(p.add_depth(ms(5), img(2)));
  EXPECT_EQ(d.depth, 1);
}

TEST(FramePairerTest, BadOptionsThrow) {
  EXPECT_THROW(FramePairer({0.0, 4, true}, nullptr), std::invalid_argument);
  EXPECT_THROW(FramePairer({0.01, 0, true}, nullptr), std::invalid_argument);
}

TEST(ClockMapperTest, TheOffsetIsTheFastestDeliveryAndKeepsTheSpacing) {
  ClockMapper c;
  // Source clock 1000 s ahead of robotd's; deliveries 5, 2, 4 ms.
  const std::int64_t ahead = 1'000'000;  // ms
  auto r1 = c.map(ms(ahead + 100), ms(105));
  ASSERT_TRUE(r1.t);
  EXPECT_EQ(*r1.t, ms(100 + 5));  // first sample: offset = its own delivery
  auto r2 = c.map(ms(ahead + 200), ms(202));
  ASSERT_TRUE(r2.t);
  EXPECT_EQ(*r2.t, ms(200 + 2));  // faster: the offset follows it down
  auto r3 = c.map(ms(ahead + 300), ms(304));
  ASSERT_TRUE(r3.t);
  EXPECT_EQ(r3.t->ns(), ms(302).ns() + 1000);  // +1 us creep
  EXPECT_NEAR(r3.latency_s, 0.002, 1e-5);
  EXPECT_NEAR(c.offset_s(), -1000.0 + 0.002, 1e-5);
}

TEST(ClockMapperTest, FutureAndStaleStampsAreRejectedUntilTheyPersist) {
  ClockMapper c({1.0, 0.5, 1000, 3});
  ASSERT_TRUE(c.map(ms(1000), ms(1000)).t);
  auto fut = c.map(ms(3000), ms(1010));  // 2 s ahead
  EXPECT_FALSE(fut.t);
  EXPECT_EQ(fut.reason, Reason::kStampFuture);
  auto old = c.map(ms(-1000), ms(1020));  // 2 s behind
  EXPECT_FALSE(old.t);
  EXPECT_EQ(old.reason, Reason::kStampStale);
  ASSERT_TRUE(c.map(ms(1030), ms(1030)).t);  // a good one resets the run
  EXPECT_EQ(c.relocks(), 0u);
  // The source clock jumped by +10 s: rejected twice, then the offset is taken anew.
  EXPECT_FALSE(c.map(ms(11040), ms(1040)).t);
  EXPECT_FALSE(c.map(ms(11050), ms(1050)).t);
  auto relocked = c.map(ms(11060), ms(1060));
  ASSERT_TRUE(relocked.t);
  EXPECT_EQ(*relocked.t, ms(1060));
  EXPECT_EQ(c.relocks(), 1u);
}

TEST(HealthTest, RatesReasonsAndStoppedStreams) {
  Health h(0.5);
  h.expect(Stream::kColor);
  h.expect(Stream::kImu);
  EXPECT_TRUE(h.snapshot(ms(0)).stopped().empty());  // nothing yet: waiting, not stopped
  h.received(Stream::kColor, ms(1000));
  EXPECT_TRUE(h.snapshot(ms(1400)).stopped().empty());  // the IMU has the timeout to begin too
  for (int i = 1; i < 60; ++i) {
    h.received(Stream::kColor, ms(1000 + 33 * i));
    h.accepted(Stream::kColor, 0.004);
  }
  h.count(Stream::kColor, Reason::kEncoding, 2);
  h.count(Stream::kColor, Reason::kOutOfOrder);
  h.count(Stream::kColor, Reason::kUnpaired);
  const HealthSnapshot s = h.snapshot(ms(1000 + 33 * 59));
  const StreamSnapshot& c = s.streams[0];
  EXPECT_TRUE(c.up);
  EXPECT_NEAR(c.rate_hz, 30.0, 0.6);
  EXPECT_DOUBLE_EQ(c.latency_p99_s, 0.004);
  EXPECT_EQ(c.out_of_order(), 1u);
  ASSERT_EQ(s.stopped().size(), 1u);  // the IMU never came
  EXPECT_EQ(s.stopped()[0], Stream::kImu);
  EXPECT_FALSE(h.snapshot(ms(1000 + 33 * 59 + 600)).streams[0].up);

  const std::string m = metrics_text(s, "ros2");
  EXPECT_NE(m.find(R"(robotd_source_rejected_total{source="ros2",stream="color",reason="encoding"} 2)"), std::string::npos);
  EXPECT_NE(m.find(R"(robotd_source_dropped_total{source="ros2",stream="color",reason="unpaired"} 1)"), std::string::npos);
  EXPECT_NE(m.find(R"(robotd_source_up{source="ros2",stream="imu"} 0)"), std::string::npos);
  EXPECT_EQ(m.find("stream=\"depth\""), std::string::npos);  // not expected: not listed
}

}  // namespace
}  // namespace server::live
