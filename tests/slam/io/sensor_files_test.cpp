#include "slam/io/sensor_files.hpp"

#include <gtest/gtest.h>

#include <numbers>

#include "test_util.hpp"

namespace slam::io {
namespace {

using testing::expect_error_containing;
using testing::fixture;

TEST(IoSensorFiles, ImuRowsAndRepeatedStampCount) {
  ImuReader reader(fixture("repeated/imu.txt"));
  std::vector<api::ImuSample> samples;
  while (auto s = reader.next()) samples.push_back(*s);
  ASSERT_EQ(samples.size(), 3u);
  EXPECT_EQ(samples[1].t, api::Time::from_ns(1'005'000'000));
  EXPECT_EQ(samples[1].gyro_radps.x(), 0.2);
  EXPECT_EQ(samples[1].accel_mps2.z(), 9.81);
  EXPECT_EQ(reader.report().repeated_stamps, 1u);
  EXPECT_EQ(reader.report().samples, 3u);
}

TEST(IoSensorFiles, NonMonotonicImuIsAnErrorWithFileAndLine) {
  expect_error_containing(
      [] {
        ImuReader reader(fixture("nonmonotonic/imu.txt"));
        while (reader.next()) {
        }
      },
      "imu.txt:5:");
}

TEST(IoSensorFiles, WheelTicksAreConvertedToRadians) {
  WheelReader reader(fixture("ticks/wheels.txt"), {.encoder_ticks_per_rev = 4096.0});
  std::vector<api::WheelSample> s;
  while (auto w = reader.next()) s.push_back(*w);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_DOUBLE_EQ(s[1].left_rad, std::numbers::pi / 2);
  EXPECT_DOUBLE_EQ(s[1].right_rad, -std::numbers::pi);
  EXPECT_DOUBLE_EQ(s[2].left_rad, 2 * std::numbers::pi);
  EXPECT_DOUBLE_EQ(s[2].right_rad, 4 * std::numbers::pi);
}

TEST(IoSensorFiles, WheelRadiansReadAsTicksAreAnError) {
  expect_error_containing(
      [] {
        WheelReader reader(fixture("ticks/wheels_radians.txt"), {.encoder_ticks_per_rev = 4096.0});
        while (reader.next()) {
        }
      },
      "wheels_radians.txt:2: field 2 is not an integer tick count");
  WheelReader radians(fixture("ticks/wheels_radians.txt"));
  radians.next();
  EXPECT_EQ(radians.next()->right_rad, 0.5);
}

TEST(IoSensorFiles, SlipIntervalsSortedWithWheels) {
  const auto slips = read_slip_intervals(fixture("slip/slip.txt"));
  ASSERT_EQ(slips.size(), 3u);
  EXPECT_EQ(slips[0].wheel, api::SlipInterval::Wheel::kLeft);
  EXPECT_EQ(slips[0].t_start, api::Time::from_ns(1'000'000'000));
  EXPECT_EQ(slips[0].t_end, api::Time::from_ns(1'500'000'000));
  EXPECT_EQ(slips[1].wheel, api::SlipInterval::Wheel::kRight);
  EXPECT_EQ(slips[2].wheel, api::SlipInterval::Wheel::kBoth);
  expect_error_containing([] { read_slip_intervals(fixture("slip/slip_bad_wheel.txt")); },
                          "slip_bad_wheel.txt:2: wheel must be left, right or both, found 'front'");
}

TEST(IoSensorFiles, ImageListMissingFileIsAnErrorOrCountedSkip) {
  const testing::TempDir dir;
  testing::write_text(dir / "rgb.txt", "1.0 rgb/a.png\n2.0 rgb/b.png\n3.0 rgb/c.png\n");
  testing::write_text(dir / "rgb/a.png", "");
  testing::write_text(dir / "rgb/c.png", "");
  expect_error_containing(
      [&] {
        ImageListReader list(dir / "rgb.txt", dir.path());
        while (list.next()) {
        }
      },
      "rgb.txt:2: image file " + (dir / "rgb/b.png").string() + " does not exist");
  ImageListOptions skip;
  skip.skip_missing_files = true;
  ImageListReader list(dir / "rgb.txt", dir.path(), skip);
  std::vector<std::string> names;
  while (auto e = list.next()) names.push_back(e->file.filename().string());
  EXPECT_EQ(names, (std::vector<std::string>{"a.png", "c.png"}));
  EXPECT_EQ(list.report().samples, 2u);
  EXPECT_EQ(list.report().missing_files, 1u);
}

TEST(IoSensorFiles, LinesAreExactAndReadBack) {
  api::ImuSample imu;
  imu.t = api::Time::from_ns(1'000'000'001);
  imu.gyro_radps = {0.1, -2.5e-7, 0.0};
  imu.accel_mps2 = {1.0 / 3.0, 9.81, -0.0};
  EXPECT_EQ(format_imu_line(imu), "1.000000001 0.1 -2.5e-07 0 0.3333333333333333 9.81 -0");
  api::WheelSample w;
  w.t = api::Time::from_ns(2'000'000'000);
  w.left_rad = std::numbers::pi;
  w.right_rad = -0.0001;
  EXPECT_EQ(format_wheel_line(w, 4096.0), "2.000000000 2048 0");
  EXPECT_EQ(format_slip_line(
                {api::Time::from_ns(1), api::Time::from_ns(2), api::SlipInterval::Wheel::kRight}),
            "0.000000001 0.000000002 right");
  imu.gyro_radps.x() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(format_imu_line(imu), DatasetError);
}

}  // namespace
}  // namespace slam::io
