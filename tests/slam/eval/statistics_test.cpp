#include "slam/eval/statistics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "slam/eval/error.hpp"

namespace slam::eval {
namespace {

TEST(EvalStatisticsTest, MatchesNumpyOnAnEvenCount) {
  // numpy: rmse sqrt((1+4+9+16)/4) = sqrt(7.5); mean 2.5; median (2+3)/2 = 2.5;
  // std (population) sqrt(((1.5)^2+(0.5)^2+(0.5)^2+(1.5)^2)/4) = sqrt(1.25).
  const std::vector<double> v{4.0, 1.0, 3.0, 2.0};
  const ErrorStats s = error_stats(v);
  EXPECT_EQ(s.count, 4u);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(7.5));
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.stddev, std::sqrt(1.25));
  EXPECT_DOUBLE_EQ(s.min, 1.0);
  EXPECT_DOUBLE_EQ(s.max, 4.0);
}

TEST(EvalStatisticsTest, MedianOfAnOddCountIsTheMiddleValue) {
  const std::vector<double> v{10.0, 0.5, 2.0};
  EXPECT_DOUBLE_EQ(error_stats(v).median, 2.0);
  const std::vector<double> one{0.25};
  const ErrorStats s = error_stats(one);
  EXPECT_DOUBLE_EQ(s.median, 0.25);
  EXPECT_DOUBLE_EQ(s.stddev, 0.0);
}

TEST(EvalStatisticsTest, EmptyIsAnError) {
  EXPECT_THROW(error_stats(std::vector<double>{}), EvalError);
}

}  // namespace
}  // namespace slam::eval
