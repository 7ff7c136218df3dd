#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "api/json.hpp"

namespace {

using nlohmann::json;

TEST(CalibrationJsonTest, RoundTripsEveryField) {
  api::Calibration c;
  c.camera = {640, 480, 517.3, 516.5, 318.6, 255.3, {0.2624, -0.9531, -0.0054, 0.0026, 1.1633}};
  c.depth_scale = 1000.0;
  c.T_body_camera.translation() = Eigen::Vector3d(0.1, 0.0, 0.5);
  c.T_body_camera.linear() =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  c.wheel_radius_m = 0.1;
  c.track_width_m = 0.5;
  c.encoder_ticks_per_rev = 4096;
  c.imu.gyro_noise_density = 1e-3;
  c.camera_imu_time_offset_s = 0.004;

  const api::Calibration back = api::calibration_from_json(json::parse(api::to_json(c).dump()));
  EXPECT_EQ(back.camera.width, 640);
  EXPECT_DOUBLE_EQ(back.camera.fx, 517.3);
  EXPECT_EQ(back.camera.distortion, c.camera.distortion);
  EXPECT_DOUBLE_EQ(back.depth_scale, 1000.0);
  EXPECT_TRUE(back.T_body_camera.isApprox(c.T_body_camera, 1e-12));
  EXPECT_DOUBLE_EQ(back.wheel_radius_m, 0.1);
  EXPECT_DOUBLE_EQ(back.track_width_m, 0.5);
  ASSERT_TRUE(back.encoder_ticks_per_rev.has_value());
  EXPECT_DOUBLE_EQ(*back.encoder_ticks_per_rev, 4096);
  EXPECT_DOUBLE_EQ(back.imu.gyro_noise_density, 1e-3);
  EXPECT_DOUBLE_EQ(back.camera_imu_time_offset_s, 0.004);
}

TEST(CalibrationJsonTest, MissingKeysKeepDefaults) {
  const api::Calibration c = api::calibration_from_json(json::parse(R"({"wheel_radius_m": 0.2})"));
  EXPECT_DOUBLE_EQ(c.wheel_radius_m, 0.2);
  EXPECT_DOUBLE_EQ(c.track_width_m, api::Calibration{}.track_width_m);
  EXPECT_FALSE(c.encoder_ticks_per_rev.has_value());
}

void expect_error(const char* text, const std::string& needle) {
  try {
    api::calibration_from_json(json::parse(text));
    ADD_FAILURE() << "accepted: " << text;
  } catch (const api::JsonError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(CalibrationJsonTest, RejectsUnknownKeysWrongTypesAndBadValues) {
  expect_error(R"({"wheel_radius": 0.2})", "calibration.wheel_radius: unknown key");
  expect_error(R"({"camera": {"fx": "500"}})", "calibration.camera.fx: expected a number");
  expect_error(R"({"camera": {"fx": -1}})", "calibration.camera.fx: must be > 0");
  expect_error(R"({"camera": {"distortion": [1, 2, 3]}})", "calibration.camera.distortion");
  expect_error(R"({"T_body_imu": {"rotation_xyzw": [0, 0, 0, 2]}})", "not a unit quaternion");
  expect_error(R"({"T_body_imu": {"translation_m": [0, 0]}})", "expected 3 numbers");
  expect_error(R"({"camera": {"width": 1.5}})", "expected an integer");
  expect_error(R"([1, 2])", "expected an object");
}

}  // namespace
