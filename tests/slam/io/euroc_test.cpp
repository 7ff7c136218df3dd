#include "slam/io/euroc.hpp"

#include <gtest/gtest.h>

#include "slam/io/dataset.hpp"
#include "test_util.hpp"

namespace slam::io {
namespace {

using testing::expect_error_containing;

std::filesystem::path micro() { return testing::shared_data("euroc_V1_01_easy_micro"); }

#define SKIP_WITHOUT_EUROC()                                                      \
  if (!std::filesystem::exists(micro())) {                                        \
    GTEST_SKIP() << "shared data absent: " << micro() << " (EuRoC micro sample)"; \
  }

TEST(EurocReader, CalibrationFromSensorYaml) {
  SKIP_WITHOUT_EUROC();
  const api::Calibration c = read_euroc_calibration(micro() / "mav0");
  EXPECT_EQ(c.camera.fx, 458.654);
  EXPECT_EQ(c.camera.fy, 457.296);
  EXPECT_EQ(c.camera.cx, 367.215);
  EXPECT_EQ(c.camera.cy, 248.375);
  EXPECT_EQ(c.camera.width, 752);
  EXPECT_EQ(c.camera.height, 480);
  EXPECT_EQ(c.camera.distortion,
            (std::vector<double>{-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05}));
  // cam0's T_BS, first row and translation.
  const Eigen::Matrix4d T = c.T_body_camera.matrix();
  EXPECT_NEAR(T(0, 0), 0.0148655429818, 1e-9);
  EXPECT_NEAR(T(0, 1), -0.999880929698, 1e-9);
  EXPECT_NEAR(T(0, 3), -0.0216401454975, 1e-12);
  EXPECT_NEAR(T(1, 3), -0.064676986768, 1e-12);
  EXPECT_NEAR(T(2, 3), 0.00981073058949, 1e-12);
  EXPECT_LT((c.T_body_camera.rotation().transpose() * c.T_body_camera.rotation() -
             Eigen::Matrix3d::Identity())
                .norm(),
            1e-12);
  EXPECT_TRUE(c.T_body_imu.isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_EQ(c.imu.gyro_noise_density, 1.6968e-04);
  EXPECT_EQ(c.imu.gyro_random_walk, 1.9393e-05);
  EXPECT_EQ(c.imu.accel_noise_density, 2.0e-3);
  EXPECT_EQ(c.imu.accel_random_walk, 3.0e-3);
}

TEST(EurocReader, PlaysTheMicroSampleInTimeOrder) {
  SKIP_WITHOUT_EUROC();
  DatasetPlayer player(micro());
  EXPECT_EQ(player.files().layout, DatasetLayout::kEuroc);
  EXPECT_EQ(player.calibration().camera.fx, 458.654);
  std::size_t frames = 0, imu = 0;
  api::Time last;
  bool first = true;
  while (auto sample = player.next()) {
    const api::Time t = sample_time(*sample);
    if (!first) {
      ASSERT_LE(last, t);
    }
    first = false;
    last = t;
    if (const auto* f = std::get_if<api::ImageFrame>(&*sample)) {
      ++frames;
      EXPECT_EQ(f->color.format, api::PixelFormat::kMono8);
      EXPECT_EQ(f->color.width, 752);
      EXPECT_EQ(f->color.height, 480);
      EXPECT_TRUE(f->depth.empty());
      if (frames == 1) {
        EXPECT_EQ(f->t, api::Time::from_ns(1403715273262142976));
      }
    } else if (std::holds_alternative<api::ImuSample>(*sample)) {
      ++imu;
    }
  }
  EXPECT_EQ(frames, 95u);
  EXPECT_GT(imu, 10'000u);
  EXPECT_LT(imu, 100'000u);
  const PlayerReport report = player.report();
  ASSERT_EQ(report.streams.size(), 2u);  // cam0, imu0
  EXPECT_EQ(report.streams[1].samples, imu);
  // cam1/data.csv lists 4 images that are not there: a counted warning at open, no crash.
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_NE(report.warnings[0].find("4 of 99 listed images are missing"), std::string::npos)
      << report.warnings[0];
}

TEST(EurocReader, GroundTruthIsTheBodyTrajectory) {
  SKIP_WITHOUT_EUROC();
  const DatasetPlayer player(micro());
  EXPECT_FALSE(player.ground_truth(GroundTruthFrame::kCamera));
  const auto gt = player.ground_truth(GroundTruthFrame::kBody);
  ASSERT_TRUE(gt);
  EXPECT_EQ(gt->path.filename(), "groundtruth.txt");
  EXPECT_GT(gt->poses.size(), 20'000u);
  EXPECT_EQ(gt->poses.front().t, api::Time::parse_seconds("1403715274.30214"));
}

TEST(EurocReader, BadSensorYamlNamesFileAndKey) {
  const testing::TempDir dir;
  testing::write_text(dir / "sensor.yaml",
                      "%YAML:1.0\ncamera_model: pinhole\nintrinsics: [1, 2, 3]\n"
                      "resolution: [752, 480]\n");
  expect_error_containing([&] { read_euroc_camera_yaml(dir / "sensor.yaml"); },
                          "sensor.yaml: 'intrinsics' must be a list of 4 numbers");
  testing::write_text(dir / "fisheye.yaml", "%YAML:1.0\ncamera_model: omni\n");
  expect_error_containing([&] { read_euroc_camera_yaml(dir / "fisheye.yaml"); },
                          "camera_model must be 'pinhole'");
  expect_error_containing([&] { read_euroc_imu_yaml(dir / "absent.yaml"); },
                          "absent.yaml: cannot open file");
}

}  // namespace
}  // namespace slam::io
