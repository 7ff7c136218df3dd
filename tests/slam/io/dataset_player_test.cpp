#include <gtest/gtest.h>

#include <numbers>

#include "dataset_fixture.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/dataset_writer.hpp"
#include "test_util.hpp"

namespace slam::io {
namespace {

using testing::at;
using testing::expect_error_containing;
using testing::fixture;

// "imu@0.95" etc.: kind and stamp of each sample.
std::vector<std::string> sequence(DatasetPlayer& player) {
  std::vector<std::string> out;
  while (auto s = player.next()) {
    const char* kind = std::holds_alternative<api::ImageFrame>(*s)  ? "image"
                       : std::holds_alternative<api::ImuSample>(*s) ? "imu"
                                                                    : "wheels";
    out.push_back(std::string(kind) + "@" + sample_time(*s).to_string());
  }
  return out;
}

TEST(DatasetPlayer, MergesStreamsInTimeOrderImuAndWheelsFirstOnTies) {
  const testing::TempDir dir;
  DatasetWriter writer(dir / "run", testing::fixture_calibration());
  testing::write_small_dataset(writer);
  writer.finish();

  DatasetPlayer player(dir / "run");
  EXPECT_EQ(player.files().layout, DatasetLayout::kTum);
  EXPECT_EQ(sequence(player),
            (std::vector<std::string>{"imu@0.950000000", "imu@1.000000000", "wheels@1.000000000",
                                      "image@1.000000000", "imu@1.050000000", "imu@1.100000000",
                                      "wheels@1.100000000", "image@1.100000000"}));
  const PlayerReport report = player.report();
  ASSERT_EQ(report.streams.size(), 4u);  // rgb, depth, imu, wheels
  EXPECT_EQ(report.streams[0].path.filename(), "rgb.txt");
  EXPECT_EQ(report.streams[0].samples, 2u);
  EXPECT_EQ(report.streams[2].samples, 4u);
  EXPECT_EQ(report.unmatched_color, 0u);
  EXPECT_TRUE(report.warnings.empty());
}

TEST(DatasetPlayer, WithoutDecodingFramesKeepTheirStampsAndNoPixels) {
  const testing::TempDir dir;
  DatasetWriter writer(dir / "run", testing::fixture_calibration());
  testing::write_small_dataset(writer);
  writer.finish();
  PlayerOptions options;
  options.decode_images = false;
  DatasetPlayer player(dir / "run", options);
  std::size_t frames = 0;
  while (auto s = player.next()) {
    if (const auto* f = std::get_if<api::ImageFrame>(&*s)) {
      ++frames;
      EXPECT_TRUE(f->color.empty());
      EXPECT_TRUE(f->depth.empty());
      EXPECT_GT(f->t.ns(), 0);
    }
  }
  EXPECT_EQ(frames, 2u);
}

TEST(DatasetPlayer, RoundTripsWhatTheWriterWrote) {
  const testing::TempDir dir;
  const api::Calibration calibration = testing::fixture_calibration();
  DatasetWriter writer(dir / "run", calibration);
  testing::write_small_dataset(writer);
  writer.finish();

  DatasetPlayer player(dir / "run");
  EXPECT_EQ(player.calibration().camera.fx, 500.0);
  std::vector<api::ImuSample> imu;
  std::vector<api::ImageFrame> frames;
  while (auto s = player.next()) {
    if (auto* i = std::get_if<api::ImuSample>(&*s)) imu.push_back(*i);
    if (auto* f = std::get_if<api::ImageFrame>(&*s)) frames.push_back(*f);
  }
  ASSERT_EQ(imu.size(), 4u);
  EXPECT_EQ(imu[3].gyro_radps.z(), 1.0 / 3.0);  // values read back exactly
  EXPECT_EQ(imu[3].accel_mps2.z(), 9.81 + 3e-9);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(*frames[1].color.data, *testing::color_image(10).data);
  EXPECT_EQ(*frames[1].depth.data, *testing::depth_image(5100).data);
  EXPECT_EQ(frames[1].depth.depth_scale, 5000.0);

  const auto slips = player.slip_intervals();
  ASSERT_EQ(slips.size(), 1u);
  EXPECT_EQ(slips[0].t_start, at(1.02));
  EXPECT_EQ(slips[0].wheel, api::SlipInterval::Wheel::kLeft);

  const auto body = player.ground_truth(GroundTruthFrame::kBody);
  const auto camera = player.ground_truth(GroundTruthFrame::kCamera);
  ASSERT_TRUE(body && camera);
  ASSERT_EQ(camera->poses.size(), 2u);
  // groundtruth.txt = T_world_body * T_body_camera.
  const Eigen::Vector3d expected =
      Eigen::Vector3d(0.1, 0.0, 0.0) + calibration.T_body_camera.translation();
  EXPECT_LT((camera->poses[1].p - expected).norm(), 1e-9);
  EXPECT_EQ(body->poses[1].p.x(), 0.1);
}

TEST(DatasetPlayer, NonMonotonicStampIsAnErrorWithFileAndLine) {
  DatasetPlayer player(fixture("nonmonotonic"));
  expect_error_containing(
      [&] {
        while (player.next()) {
        }
      },
      "nonmonotonic/imu.txt:5: timestamp 1.004000000 s is earlier");
}

TEST(DatasetPlayer, WheelTicksBecomeRadians) {
  DatasetPlayer player(fixture("ticks"));
  EXPECT_EQ(player.calibration().encoder_ticks_per_rev, 4096.0);
  std::vector<api::WheelSample> wheels;
  while (auto s = player.next()) wheels.push_back(std::get<api::WheelSample>(*s));
  ASSERT_EQ(wheels.size(), 3u);
  EXPECT_DOUBLE_EQ(wheels[1].left_rad, std::numbers::pi / 2);
  EXPECT_DOUBLE_EQ(wheels[2].right_rad, 4 * std::numbers::pi);
}

TEST(DatasetPlayer, EmptyAssociationIsAnError) {
  const testing::TempDir dir;
  testing::write_text(dir / "rgb.txt", "1.00 rgb/a.png\n2.00 rgb/b.png\n");
  testing::write_text(dir / "depth.txt", "1.50 depth/a.png\n");
  for (const char* f : {"rgb/a.png", "rgb/b.png", "depth/a.png"}) testing::write_text(dir / f, "");
  expect_error_containing([&] { DatasetPlayer player(dir.path()); },
                          "empty association: no color image of rgb.txt (2 rows) has a depth "
                          "image of depth.txt (1 rows) within 0.02");
}

TEST(DatasetPlayer, MissingOrEmptyFolderIsAnError) {
  const testing::TempDir dir;
  expect_error_containing([&] { DatasetPlayer player(dir / "absent"); }, "absent: not a folder");
  expect_error_containing([&] { DatasetPlayer player(dir.path()); }, "no dataset here");
}

TEST(DatasetPlayer, MissingImageIsAnErrorWhenReached) {
  const testing::TempDir dir;
  testing::write_text(dir / "rgb.txt", "1.00 rgb/a.png\n");
  expect_error_containing(
      [&] { DatasetPlayer player(dir.path()); },
      "rgb.txt:1: image file " + (dir / "rgb/a.png").string() + " does not exist");
  PlayerOptions skip;
  skip.skip_missing_images = true;
  DatasetPlayer skipping(dir.path(), skip);
  EXPECT_FALSE(skipping.next());
  EXPECT_EQ(skipping.report().streams.at(0).missing_files, 1u);
}

PlayerOptions camera(const char* name) {
  PlayerOptions options;
  options.tum_camera = name;
  return options;
}

TEST(DatasetPlayer, CalibrationFallsBackToTumIntrinsicsByFolderName) {
  const testing::TempDir dir;
  const auto root = dir / "rgbd_dataset_freiburg2_xyz";
  testing::write_text(root / "imu.txt", "1.0 0 0 0 0 0 9.81\n");
  const DatasetPlayer player(root);
  ASSERT_TRUE(player.has_calibration());
  EXPECT_EQ(player.calibration().camera.fx, 520.9);
  EXPECT_EQ(player.calibration().depth_scale, 5000.0);
  ASSERT_EQ(player.report().warnings.size(), 1u);

  const DatasetPlayer named(root, camera("fr3"));
  EXPECT_EQ(named.calibration().camera.fx, 535.4);

  testing::write_text(dir / "run" / "imu.txt", "1.0 0 0 0 0 0 9.81\n");
  const DatasetPlayer unnamed(dir / "run");
  EXPECT_FALSE(unnamed.has_calibration());
  expect_error_containing([&] { unnamed.calibration(); }, "set PlayerOptions::tum_camera");
  expect_error_containing([&] { DatasetPlayer p(dir / "run", camera("kinect")); },
                          "unknown TUM camera 'kinect'");
}

TEST(DatasetPlayer, InvalidCalibrationJsonNamesFileAndKey) {
  const testing::TempDir dir;
  testing::write_text(dir / "imu.txt", "1.0 0 0 0 0 0 9.81\n");
  testing::write_text(dir / "calibration.json", R"({"wheel_radius": 0.1})");
  expect_error_containing([&] { DatasetPlayer player(dir.path()); },
                          "calibration.json: calibration.wheel_radius: unknown key");
  testing::write_text(dir / "calibration.json", "{");
  expect_error_containing([&] { DatasetPlayer player(dir.path()); },
                          "calibration.json: invalid JSON");
}

}  // namespace
}  // namespace slam::io
