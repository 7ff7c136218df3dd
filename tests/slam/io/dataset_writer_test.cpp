#include "slam/io/dataset_writer.hpp"

#include <gtest/gtest.h>

#include <map>

#include "dataset_fixture.hpp"
#include "slam/io/calibration_file.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/text_table.hpp"
#include "test_util.hpp"

namespace slam::io {
namespace {

using testing::at;
using testing::expect_error_containing;

// Relative path -> bytes of every file under `root`.
std::map<std::string, std::string> contents(const std::filesystem::path& root) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(root)) {
    if (e.is_regular_file()) {
      out[std::filesystem::relative(e.path(), root).string()] = testing::read_bytes(e.path());
    }
  }
  return out;
}

TEST(DatasetWriter, SameInputGivesTheSameBytes) {
  const testing::TempDir dir;
  for (const char* name : {"a", "b"}) {
    DatasetWriter writer(dir / name, testing::fixture_calibration());
    testing::write_small_dataset(writer);
    writer.finish();
  }
  const auto a = contents(dir / "a");
  const auto b = contents(dir / "b");
  EXPECT_EQ(a, b);
  for (const char* f : {"calibration.json", "rgb.txt", "depth.txt", "imu.txt", "wheels.txt",
                        "slip.txt", "groundtruth.txt", "groundtruth_body.txt",
                        "rgb/1.000000000.png", "depth/1.100000000.png"}) {
    EXPECT_EQ(a.count(f), 1u) << f;
  }
  EXPECT_EQ(a.at("rgb.txt"),
            "# timestamp filename\n1.000000000 rgb/1.000000000.png\n"
            "1.100000000 rgb/1.100000000.png\n");
  EXPECT_EQ(a.at("wheels.txt"), "# timestamp left right\n1.000000000 0 0\n1.100000000 0.5 0.25\n");
  EXPECT_EQ(a.at("slip.txt"), "# t_start t_end wheel\n1.020000000 1.080000000 left\n");
}

TEST(DatasetWriter, BytesDoNotDependOnTheEncoderThreads) {
  const testing::TempDir dir;
  for (int threads : {0, 1, 3}) {
    DatasetWriterOptions options;
    options.image_threads = threads;
    DatasetWriter writer(dir / std::to_string(threads), testing::fixture_calibration(), options);
    testing::write_small_dataset(writer);
    writer.finish();
  }
  EXPECT_EQ(contents(dir / "0"), contents(dir / "1"));
  EXPECT_EQ(contents(dir / "0"), contents(dir / "3"));
}

TEST(DatasetWriter, AnImageThatFailsInTheBackgroundFailsFinishAndLeavesTheFolderIncomplete) {
  const testing::TempDir dir;
  DatasetWriter writer(dir / "run", testing::fixture_calibration());
  api::Image broken;
  broken.width = 4;
  broken.height = 4;
  broken.format = api::PixelFormat::kRgb8;
  broken.step = 12;
  broken.data = std::make_shared<const std::vector<std::uint8_t>>(8);  // 48 bytes needed
  writer.add(api::ImageFrame{api::Time::from_ns(1), broken, {}});
  expect_error_containing([&] { writer.finish(); }, "inconsistent image buffer");
  EXPECT_FALSE(std::filesystem::exists(dir / "run"));
  EXPECT_TRUE(std::filesystem::exists(dir / "run.incomplete/.incomplete"));
}

TEST(DatasetWriter, FolderIsMarkedIncompleteUntilFinish) {
  const testing::TempDir dir;
  const auto final_dir = dir / "run";
  const auto partial = dir / "run.incomplete";
  {
    DatasetWriter writer(final_dir, testing::fixture_calibration());
    testing::write_small_dataset(writer);
    EXPECT_EQ(writer.current_dir(), partial);
    EXPECT_FALSE(std::filesystem::exists(final_dir));
    EXPECT_TRUE(std::filesystem::exists(partial / ".incomplete"));
    expect_error_containing([&] { DatasetPlayer player(partial); }, "incomplete dataset");
    // Destroyed without finish(), as after an exception: nothing looks complete.
  }
  EXPECT_FALSE(std::filesystem::exists(final_dir));
  EXPECT_TRUE(std::filesystem::exists(partial / ".incomplete"));

  DatasetWriter writer(final_dir, testing::fixture_calibration());  // replaces the stale one
  testing::write_small_dataset(writer);
  writer.finish();
  EXPECT_EQ(writer.current_dir(), final_dir);
  EXPECT_FALSE(std::filesystem::exists(partial));
  EXPECT_FALSE(std::filesystem::exists(final_dir / ".incomplete"));
  EXPECT_NO_THROW(DatasetPlayer player(final_dir));
  EXPECT_THROW(writer.add(api::ImuSample{}), DatasetError);
}

TEST(DatasetWriter, RefusesAnExistingFolderUnlessOverwrite) {
  const testing::TempDir dir;
  std::filesystem::create_directories(dir / "run");
  testing::write_text(dir / "run" / "old.txt", "old");
  expect_error_containing([&] { DatasetWriter w(dir / "run", api::Calibration{}); },
                          "already exists");
  DatasetWriter writer(dir / "run", api::Calibration{}, {.overwrite = true});
  writer.add(api::ImuSample{at(1.0), {}, {}});
  writer.finish();
  EXPECT_FALSE(std::filesystem::exists(dir / "run" / "old.txt"));
  EXPECT_TRUE(std::filesystem::exists(dir / "run" / "imu.txt"));
}

TEST(DatasetWriter, RejectsStampsThatDoNotIncrease) {
  const testing::TempDir dir;
  DatasetWriter writer(dir / "run", api::Calibration{});
  writer.add(api::ImuSample{at(1.0), {}, {}});
  expect_error_containing(
      [&] {
        writer.add(api::ImuSample{at(1.0), {}, {}});
      },
      "imu.txt: stamp 1.000000000 s is not after the previous one");
  writer.add(api::WheelSample{at(0.5), 0.0, 0.0});  // streams are independent
  expect_error_containing(
      [&] {
        writer.add(api::SlipInterval{at(2.0), at(1.0), api::SlipInterval::Wheel::kBoth});
      },
      "ends");
}

TEST(DatasetWriter, WheelsInTicksWhenTheCalibrationSaysSo) {
  const testing::TempDir dir;
  api::Calibration c;
  c.encoder_ticks_per_rev = 1000.0;
  DatasetWriter writer(dir / "run", c);
  writer.add(api::WheelSample{at(1.0), 2.0 * 3.14159265358979323846, -3.14159265358979323846});
  writer.finish();
  EXPECT_EQ(testing::read_bytes(dir / "run" / "wheels.txt"),
            "# timestamp left right\n1.000000000 1000 -500\n");
  DatasetPlayer player(dir / "run");
  const auto w = std::get<api::WheelSample>(*player.next());
  EXPECT_DOUBLE_EQ(w.left_rad, 2.0 * 3.14159265358979323846);
}

TEST(DatasetWriter, CalibrationJsonRoundTripsAndTheDocumentedExampleReads) {
  const api::Calibration example =
      read_calibration_json(testing::fixture("calibration_example.json"));
  EXPECT_EQ(example.camera.fx, 615.0);
  EXPECT_EQ(example.encoder_ticks_per_rev, 4096.0);
  // camera z = body x, camera x = -body y, camera y = -body z.
  const Eigen::Matrix3d R = example.T_body_camera.rotation();
  EXPECT_LT((R.col(2) - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  EXPECT_LT((R.col(0) + Eigen::Vector3d::UnitY()).norm(), 1e-12);

  const testing::TempDir dir;
  write_calibration_json(dir / "calibration.json", example);
  const api::Calibration back = read_calibration_json(dir / "calibration.json");
  EXPECT_EQ(back.camera.fx, example.camera.fx);
  EXPECT_EQ(back.track_width_m, example.track_width_m);
  EXPECT_TRUE(back.T_body_camera.isApprox(example.T_body_camera, 1e-15));
  EXPECT_EQ(back.imu.gyro_random_walk, example.imu.gyro_random_walk);
}

}  // namespace
}  // namespace slam::io
