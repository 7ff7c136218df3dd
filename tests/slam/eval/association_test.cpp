#include "slam/eval/association.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <tuple>

#include "slam/eval/error.hpp"

namespace slam::eval {
namespace {

std::vector<api::Time> stamps(std::initializer_list<const char*> seconds) {
  std::vector<api::Time> out;
  for (const char* s : seconds) out.push_back(api::Time::parse_seconds(s));
  return out;
}

/// associate.py transcribed literally (O(n m)): the reference the windowed version must match.
std::vector<Association> associate_py(const std::vector<api::Time>& first,
                                      const std::vector<api::Time>& second, std::int64_t offset_ns,
                                      std::int64_t max_difference_ns) {
  std::vector<std::tuple<std::int64_t, std::size_t, std::size_t>> potential;
  for (std::size_t a = 0; a < first.size(); ++a) {
    for (std::size_t b = 0; b < second.size(); ++b) {
      const std::int64_t d = std::abs(first[a].ns() - (second[b].ns() + offset_ns));
      if (d < max_difference_ns) potential.emplace_back(d, a, b);
    }
  }
  std::sort(potential.begin(), potential.end());
  std::vector<bool> first_left(first.size(), true);
  std::vector<bool> second_left(second.size(), true);
  std::vector<Association> matches;
  for (const auto& [d, a, b] : potential) {
    if (first_left[a] && second_left[b]) {
      first_left[a] = false;
      second_left[b] = false;
      matches.push_back({a, b});
    }
  }
  std::sort(matches.begin(), matches.end(), [](auto& x, auto& y) {
    return std::tie(x.gt_index, x.est_index) < std::tie(y.gt_index, y.est_index);
  });
  return matches;
}

TEST(AssociationTest, TakesTheSmallestDifferenceFirstNotTheFirstStamp) {
  // gt 0.000 and 0.015 both lie within 0.02 s of est 0.010; the pair with the smaller difference
  // (0.015, 5 ms) wins even though gt 0.000 comes first. est 0.030 then takes nothing: its only
  // candidate, gt 0.015, is used.
  const auto gt = stamps({"0.000", "0.015"});
  const auto est = stamps({"0.010", "0.030"});
  const auto m = associate(gt, est, {0.02, 0.0});
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0], (Association{1, 0}));
}

TEST(AssociationTest, EachStampIsUsedOnceAndMatchesAreSortedByGroundTruth) {
  // Candidates: (5 ms, gt0, est0), (5 ms, gt1, est2), (12 ms, gt0, est1); est1 loses gt0 to est0.
  // est 0.26 and 0.50 have no gt within 20 ms.
  const auto gt = stamps({"0.00", "0.10", "0.20", "0.30"});
  const auto est = stamps({"0.005", "0.012", "0.095", "0.26", "0.50"});
  const auto m = associate(gt, est, {0.02, 0.0});
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0], (Association{0, 0}));
  EXPECT_EQ(m[1], (Association{1, 2}));
}

TEST(AssociationTest, BreaksTiesByGroundTruthThenEstimateStamp) {
  // est 0.990 and 1.010 are both 10 ms from gt 1.000: the earlier estimate stamp wins.
  // gt 1.990 and 2.010 are both 10 ms from est 2.000: the earlier ground-truth stamp wins.
  const auto gt = stamps({"1.000", "1.990", "2.010"});
  const auto est = stamps({"0.990", "1.010", "2.000"});
  const auto m = associate(gt, est, {0.02, 0.0});
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0], (Association{0, 0}));
  EXPECT_EQ(m[1], (Association{1, 2}));
}

TEST(AssociationTest, MaxDifferenceIsStrict) {
  const auto gt = stamps({"1.000000000", "2.000000000"});
  const auto est = stamps({"1.020000000", "2.019999999"});
  const auto m = associate(gt, est, {0.02, 0.0});
  ASSERT_EQ(m.size(), 1u);  // exactly 0.02 s apart is out; 1 ns less is in
  EXPECT_EQ(m[0], (Association{1, 1}));
  EXPECT_EQ(associate(gt, est, {0.03, 0.0}).size(), 2u);
}

TEST(AssociationTest, OffsetIsAddedToTheEstimateStamps) {
  // The estimate's clock runs 0.5 s behind: without the offset nothing associates.
  const auto gt = stamps({"10.0", "10.1", "10.2"});
  const auto est = stamps({"9.501", "9.601", "9.701"});
  EXPECT_TRUE(associate(gt, est, {0.02, 0.0}).empty());
  const auto m = associate(gt, est, {0.02, 0.5});
  ASSERT_EQ(m.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(m[k], (Association{k, k}));
  EXPECT_TRUE(associate(gt, est, {0.02, -0.5}).empty());
}

TEST(AssociationTest, MatchesALiteralTranscriptionOfAssociatePy) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 60; ++trial) {
    // Irregular stamps at ~30 Hz and ~100 Hz with jitter and gaps, ns resolution.
    auto make = [&](double rate_hz, int n) {
      std::uniform_int_distribution<std::int64_t> jitter(
          0, static_cast<std::int64_t>(1.6e9 / rate_hz));
      std::vector<api::Time> s;
      std::int64_t t = 1'000'000'000'000 + jitter(rng);
      for (int i = 0; i < n; ++i) {
        s.push_back(api::Time::from_ns(t));
        t += 1 + jitter(rng);
      }
      return s;
    };
    const auto gt = make(100.0, 300);
    const auto est = make(30.0, 90);
    const double max_diff = std::uniform_real_distribution<double>(0.001, 0.05)(rng);
    const double offset = std::uniform_real_distribution<double>(-0.05, 0.05)(rng);
    const auto expected =
        associate_py(gt, est, std::llround(offset * 1e9), std::llround(max_diff * 1e9));
    EXPECT_EQ(associate(gt, est, {max_diff, offset}), expected) << "trial " << trial;
  }
}

TEST(AssociationTest, RejectsUnsortedStampsAndBadOptions) {
  const auto sorted = stamps({"1", "2", "3"});
  const auto unsorted = stamps({"1", "3", "2"});
  EXPECT_THROW(associate(unsorted, sorted), EvalError);
  EXPECT_THROW(associate(sorted, unsorted), EvalError);
  EXPECT_THROW(associate(sorted, sorted, {0.0, 0.0}), EvalError);
  EXPECT_THROW(associate(sorted, sorted, {-0.02, 0.0}), EvalError);
  EXPECT_THROW(associate(sorted, sorted, {std::nan(""), 0.0}), EvalError);
  EXPECT_THROW(associate(sorted, sorted, {0.02, 1e12}), EvalError);
  EXPECT_TRUE(associate({}, sorted).empty());
}

TEST(AssociationTest, ClosestIndexFollowsTheScriptsBisection) {
  // Traced by hand through evaluate_rpe.py's find_closest_index:
  // L = [0,1,2,3,4], t = 2.5: visits 2 (|.5| best), 4, 3 (|.5|, not better): 2, the lower.
  // L = [0,1,2,3],   t = 1.5: visits 2 (|.5| best), 1 (|.5|, not better): 2, the upper.
  const auto five = stamps({"0", "1", "2", "3", "4"});
  const auto four = stamps({"0", "1", "2", "3"});
  EXPECT_EQ(closest_index(five, api::Time::parse_seconds("2.5")), 2u);
  EXPECT_EQ(closest_index(four, api::Time::parse_seconds("1.5")), 2u);
  EXPECT_EQ(closest_index(five, api::Time::parse_seconds("3")), 3u);
  EXPECT_EQ(closest_index(five, api::Time::parse_seconds("-7")), 0u);
  EXPECT_EQ(closest_index(five, api::Time::parse_seconds("70")), 4u);
  EXPECT_THROW(closest_index({}, api::Time()), EvalError);
}

TEST(AssociationTest, ClosestIndexAlwaysReturnsANearestElement) {
  std::mt19937 rng(3);
  std::vector<api::Time> s;
  std::int64_t t = 0;
  for (int i = 0; i < 257; ++i) s.push_back(api::Time::from_ns(t += 1 + rng() % 1000));
  for (int k = 0; k < 2000; ++k) {
    const api::Time q = api::Time::from_ns(static_cast<std::int64_t>(rng() % 140000) - 5000);
    std::int64_t best = INT64_MAX;
    for (const auto& x : s) best = std::min(best, std::abs(x.ns() - q.ns()));
    EXPECT_EQ(std::abs(s[closest_index(s, q)].ns() - q.ns()), best);
  }
}

}  // namespace
}  // namespace slam::eval
