#include "slam/io/tum.hpp"

#include <gtest/gtest.h>

#include <random>

#include "test_util.hpp"

namespace slam::io {
namespace {

using testing::expect_error_containing;
using testing::fixture;

std::vector<api::Time> stamps(const std::filesystem::path& path) {
  StampedTable table(path, StampUnit::kSeconds);
  std::vector<api::Time> out;
  while (table.next()) out.push_back(table.stamp());
  return out;
}

api::Time s(const char* text) { return api::Time::parse_seconds(text); }

TEST(TumAssociation, GreedyByDifferenceAsAssociatePy) {
  // Nearest-per-color would give 1.000 -> 1.012 and 1.020 -> 1.012 (or, one-to-one in color
  // order, 1.020 -> 1.035); associate.py takes the closest pair (1.020, 1.012) first, leaving
  // 1.000 and 1.035 unmatched. Expected result computed with associate.py's code.
  const auto rgb = stamps(fixture("association/rgb.txt"));
  const auto depth = stamps(fixture("association/depth.txt"));
  const auto m = associate(rgb, depth);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(rgb[m[0].first], s("1.020"));
  EXPECT_EQ(depth[m[0].second], s("1.012"));
  EXPECT_EQ(rgb[m[1].first], s("1.100"));
  EXPECT_EQ(depth[m[1].second], s("1.115"));
  EXPECT_EQ(rgb[m[2].first], s("1.130"));
  EXPECT_EQ(depth[m[2].second], s("1.119"));
}

TEST(TumAssociation, WindowIsStrictAndTiesGoToTheEarlierStamp) {
  EXPECT_TRUE(associate({s("1.0")}, {s("1.02")}).empty());  // |a - b| < 0.02, not <=
  EXPECT_EQ(associate({s("1.0")}, {s("1.019999999")}).size(), 1u);
  // Equal differences: Python's tuple order (diff, a, b) takes the smaller a first.
  const auto m = associate({s("1.000"), s("1.020")}, {s("1.010")});
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].first, 0u);
}

TEST(TumAssociation, UnsortedInputGivesTheSameMatches) {
  const auto m =
      associate({s("1.130"), s("1.020"), s("1.100")}, {s("1.119"), s("1.012"), s("1.115")});
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0], std::make_pair(std::size_t{1}, std::size_t{1}));  // sorted by color stamp
  EXPECT_EQ(m[1], std::make_pair(std::size_t{2}, std::size_t{2}));
  EXPECT_EQ(m[2], std::make_pair(std::size_t{0}, std::size_t{0}));
}

// The streaming reader must give exactly what associate() gives on the whole lists.
TEST(TumAssociation, StreamingReaderEqualsWholeListAssociation) {
  const testing::TempDir dir;
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    // 30 Hz streams with jitter and dropouts, dense enough for chains of candidate pairs.
    std::uniform_int_distribution<int> jitter(-12'000'000, 12'000'000);
    std::uniform_int_distribution<int> drop(0, 9);
    std::vector<api::Time> rgb, depth;
    std::string rgb_txt, depth_txt;
    for (int i = 0; i < 200; ++i) {
      const std::int64_t base = 1'000'000'000 + i * 33'333'333LL;
      const auto add = [&](std::vector<api::Time>& v, std::string& txt, const char* folder) {
        if (drop(rng) == 0) return;
        const api::Time t = api::Time::from_ns(base + jitter(rng));
        if (!v.empty() && t <= v.back()) return;
        v.push_back(t);
        const std::string name = std::string(folder) + "/" + t.to_string() + ".png";
        testing::write_text(dir / name, "");
        txt += t.to_string() + " " + name + "\n";
      };
      add(rgb, rgb_txt, "rgb");
      add(depth, depth_txt, "depth");
    }
    testing::write_text(dir / "rgb.txt", rgb_txt);
    testing::write_text(dir / "depth.txt", depth_txt);
    const auto expected = associate(rgb, depth);
    AssociatedImageReader reader(ImageListReader(dir / "rgb.txt", dir.path()),
                                 ImageListReader(dir / "depth.txt", dir.path()));
    std::size_t k = 0;
    while (const auto pair = reader.next()) {
      ASSERT_LT(k, expected.size());
      EXPECT_EQ(pair->color.t, rgb[expected[k].first]) << "trial " << trial << " pair " << k;
      EXPECT_EQ(pair->depth.t, depth[expected[k].second]) << "trial " << trial << " pair " << k;
      EXPECT_EQ(pair->color.file, dir / "rgb" / (pair->color.t.to_string() + ".png"));
      ++k;
    }
    EXPECT_EQ(k, expected.size()) << "trial " << trial;
    EXPECT_EQ(reader.unmatched_color(), rgb.size() - expected.size());
    EXPECT_EQ(reader.unmatched_depth(), depth.size() - expected.size());
  }
}

TEST(TumIntrinsics, PublishedValuesByName) {
  const auto fr1 = tum_intrinsics("freiburg1");
  EXPECT_EQ(fr1.fx, 517.3);
  EXPECT_EQ(fr1.fy, 516.5);
  EXPECT_EQ(fr1.cx, 318.6);
  EXPECT_EQ(fr1.cy, 255.3);
  EXPECT_EQ(fr1.distortion, (std::vector<double>{0.2624, -0.9531, -0.0054, 0.0026, 1.1633}));
  EXPECT_EQ(tum_intrinsics("fr1").fx, 517.3);
  const auto fr2 = tum_intrinsics("fr2");
  EXPECT_EQ(fr2.fx, 520.9);
  EXPECT_EQ(fr2.cy, 249.7);
  EXPECT_EQ(fr2.distortion, (std::vector<double>{0.2312, -0.7849, -0.0033, -0.0001, 0.9172}));
  const auto fr3 = tum_intrinsics("freiburg3");
  EXPECT_EQ(fr3.fx, 535.4);
  EXPECT_EQ(fr3.fy, 539.2);
  EXPECT_EQ(fr3.distortion, (std::vector<double>(5, 0.0)));
  const auto ros = tum_intrinsics("ros_default");
  EXPECT_EQ(ros.fx, 525.0);
  EXPECT_EQ(ros.cx, 319.5);
  EXPECT_EQ(ros.cy, 239.5);
  EXPECT_TRUE(ros.distortion.empty());
  EXPECT_EQ(fr1.width, 640);
  EXPECT_EQ(fr1.height, 480);
}

TEST(TumIntrinsics, UnknownNameListsTheKnownOnes) {
  expect_error_containing([] { tum_intrinsics("freiburg4"); },
                          "unknown TUM camera 'freiburg4'; known: freiburg1 (fr1), freiburg2 "
                          "(fr2), freiburg3 (fr3), ros_default");
}

TEST(TumIntrinsics, CameraFromFolderName) {
  EXPECT_EQ(tum_camera_from_folder("/data/rgbd_dataset_freiburg2_xyz"), "freiburg2");
  EXPECT_EQ(tum_camera_from_folder("/data/rgbd_dataset_freiburg3_long_office_household/"),
            "freiburg3");
  EXPECT_EQ(tum_camera_from_folder("rgbd_dataset_freiburg1_desk"), "freiburg1");
  EXPECT_FALSE(tum_camera_from_folder("/data/my_robot_run"));
}

}  // namespace
}  // namespace slam::io
