#include "slam/io/text_table.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "test_util.hpp"

namespace slam::io {
namespace {

using testing::expect_error_containing;
using testing::fixture;

// All rows of a file as (stamp, a, b).
struct Row {
  api::Time t;
  double a, b;
};
std::vector<Row> rows(const std::string& name) {
  TextTable table(fixture(name));
  std::vector<Row> out;
  while (table.next()) {
    table.expect_fields(3, 3);
    out.push_back({table.seconds(0), table.number(1), table.number(2)});
  }
  return out;
}

void expect_three_rows(const std::vector<Row>& r, std::size_t n = 3) {
  ASSERT_EQ(r.size(), n);
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(r[i].t,
              api::Time::from_ns(1'500'000'000 + static_cast<std::int64_t>(i) * 1'000'000'000));
    EXPECT_EQ(r[i].a, 10.0 + static_cast<double>(i));
    EXPECT_EQ(r[i].b, 20.0 + static_cast<double>(i));
  }
}

TEST(IoTextTable, SkipsCommentAndBlankLines) { expect_three_rows(rows("table_comments.txt")); }

TEST(IoTextTable, SkipsACsvHeader) { expect_three_rows(rows("table_csv_header.csv"), 2); }

TEST(IoTextTable, TakesCrlfLineEnds) {
  ASSERT_NE(testing::read_bytes(fixture("table_crlf.txt")).find("\r\n"), std::string::npos)
      << "the fixture lost its CRLF line ends";
  expect_three_rows(rows("table_crlf.txt"), 2);
}

TEST(IoTextTable, TakesMixedSeparators) { expect_three_rows(rows("table_mixed_separators.txt")); }

TEST(IoTextTable, IgnoresAByteOrderMark) { expect_three_rows(rows("table_bom.txt"), 2); }

TEST(IoTextTable, MalformedNumberNamesFileAndLine) {
  expect_error_containing([] { rows("table_malformed.txt"); }, "table_malformed.txt:4:");
  expect_error_containing([] { rows("table_malformed.txt"); }, "'1x2'");
}

TEST(IoTextTable, WrongFieldCountNamesFileAndLine) {
  expect_error_containing(
      [] {
        TextTable table(fixture("table_comments.txt"));
        while (table.next()) table.expect_fields(4, 4);
      },
      "table_comments.txt:4: expected 4 fields, found 3");
}

TEST(IoTextTable, MissingFileIsAnError) {
  expect_error_containing([] { TextTable table(fixture("no_such_file.txt")); },
                          "no_such_file.txt: cannot open file");
}

TEST(IoTextTable, StampedTableDropsRepeatedStampsAndCountsThem) {
  StampedTable table(fixture("repeated/imu.txt"), StampUnit::kSeconds);
  std::vector<double> gx;
  while (table.next()) gx.push_back(table.row().number(1));
  EXPECT_EQ(gx, (std::vector<double>{0.1, 0.2, 0.4}));  // the earlier of the repeated rows stays
  EXPECT_EQ(table.report().samples, 3u);
  EXPECT_EQ(table.report().repeated_stamps, 1u);
}

TEST(IoTextTable, StampedTableRejectsStampsGoingBack) {
  expect_error_containing(
      [] {
        StampedTable table(fixture("nonmonotonic/imu.txt"), StampUnit::kSeconds);
        while (table.next()) {
        }
      },
      "nonmonotonic/imu.txt:5: timestamp 1.004000000 s is earlier than the previous row's");
}

}  // namespace
}  // namespace slam::io
