#pragma once
// A small dataset written with DatasetWriter, shared by the player and writer tests.

#include <cstring>
#include <filesystem>
#include <memory>
#include <vector>

#include "api/samples.hpp"
#include "slam/io/dataset_writer.hpp"

namespace slam::io::testing {

inline api::Image color_image(std::uint8_t value) {
  api::Image image;
  image.width = 4;
  image.height = 3;
  image.format = api::PixelFormat::kBgr8;
  image.step = 12;
  auto data = std::make_shared<std::vector<std::uint8_t>>(36);
  for (std::size_t i = 0; i < data->size(); ++i) (*data)[i] = static_cast<std::uint8_t>(value + i);
  image.data = std::move(data);
  return image;
}

inline api::Image depth_image(std::uint16_t value) {
  api::Image image;
  image.width = 4;
  image.height = 3;
  image.format = api::PixelFormat::kDepthU16;
  image.step = 8;
  auto data = std::make_shared<std::vector<std::uint8_t>>(24);
  for (int i = 0; i < 12; ++i) {
    const std::uint16_t v = static_cast<std::uint16_t>(value + i);
    std::memcpy(data->data() + 2 * i, &v, 2);
  }
  image.data = std::move(data);
  return image;
}

inline api::Time at(double seconds) { return api::Time::from_seconds(seconds); }

inline api::Calibration fixture_calibration() {
  api::Calibration c;
  c.camera.fx = 500.0;
  c.T_body_camera.translation() = Eigen::Vector3d(0.1, 0.0, 0.3);
  c.T_body_camera.linear() =
      Eigen::AngleAxisd(-0.5 * 3.14159265358979, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return c;
}

/// Frames at 1.0 and 1.1 s, IMU at 0.95 .. 1.1 s every 0.05 s, wheels at 1.0 and 1.1 s, one slip
/// interval and ground truth at 1.0 and 1.1 s.
inline void write_small_dataset(DatasetWriter& w) {
  for (int i = 0; i < 4; ++i) {
    api::ImuSample s;
    s.t = at(0.95 + 0.05 * i);
    s.gyro_radps = Eigen::Vector3d(0.01 * i, -0.02, 1.0 / 3.0);
    s.accel_mps2 = Eigen::Vector3d(0.1, 0.2, 9.81 + 1e-9 * i);
    w.add(s);
  }
  for (int i = 0; i < 2; ++i) {
    w.add(api::WheelSample{at(1.0 + 0.1 * i), 0.5 * i, 0.25 * i});
    w.add(api::ImageFrame{at(1.0 + 0.1 * i), color_image(static_cast<std::uint8_t>(10 * i)),
                          depth_image(static_cast<std::uint16_t>(5000 + 100 * i))});
    api::StampedPose pose;
    pose.t = at(1.0 + 0.1 * i);
    pose.p = Eigen::Vector3d(0.1 * i, 0.0, 0.0);
    w.add_ground_truth(pose);
  }
  w.add(api::SlipInterval{at(1.02), at(1.08), api::SlipInterval::Wheel::kLeft});
}

}  // namespace slam::io::testing
