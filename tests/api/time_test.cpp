#include "api/time.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace {

TEST(TimeTest, ParsesTumStampsExactly) {
  EXPECT_EQ(api::Time::parse_seconds("1305031102.175304").ns(), 1305031102175304000LL);
  EXPECT_EQ(api::Time::parse_seconds("1560004885.41595984").ns(), 1560004885415959840LL);
  EXPECT_EQ(api::Time::parse_seconds("12").ns(), 12000000000LL);
  EXPECT_EQ(api::Time::parse_seconds(".5").ns(), 500000000LL);
  EXPECT_EQ(api::Time::parse_seconds("-1.25").ns(), -1250000000LL);
}

TEST(TimeTest, RoundsTheTenthDecimal) {
  EXPECT_EQ(api::Time::parse_seconds("0.0000000004").ns(), 0);
  EXPECT_EQ(api::Time::parse_seconds("0.0000000005").ns(), 1);
  EXPECT_EQ(api::Time::parse_seconds("0.9999999999").ns(), 1000000000LL);
}

TEST(TimeTest, RejectsWhatIsNotADecimalNumber) {
  for (const char* bad : {"", "abc", "1.2.3", "1e9", "12s", "-", ".", "nan", "1 2"}) {
    EXPECT_THROW(api::Time::parse_seconds(bad), std::invalid_argument) << bad;
  }
}

TEST(TimeTest, ToStringRoundTrips) {
  for (std::int64_t ns : {0LL, 1LL, 1305031102175304000LL, -1250000000LL, -1LL}) {
    const auto t = api::Time::from_ns(ns);
    EXPECT_EQ(api::Time::parse_seconds(t.to_string()), t) << t.to_string();
  }
  EXPECT_EQ(api::Time::from_ns(-1).to_string(), "-0.000000001");
}

TEST(TimeTest, ArithmeticInSeconds) {
  const auto a = api::Time::parse_seconds("10.5");
  const auto b = a + 0.25;
  EXPECT_EQ(b.ns(), 10750000000LL);
  EXPECT_DOUBLE_EQ(api::seconds_between(b, a), 0.25);
  EXPECT_LT(a, b);
  EXPECT_THROW(api::Time::from_seconds(std::nan("")), std::invalid_argument);
}

}  // namespace
