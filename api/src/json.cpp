#include "api/json.hpp"

#include <cmath>
#include <nlohmann/json.hpp>

#include "object_reader.hpp"

namespace api {
namespace {

using nlohmann::json;

using detail::ObjectReader;

json pose_to_json(const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.rotation());
  const Eigen::Vector3d t = T.translation();
  return {{"translation_m", {t.x(), t.y(), t.z()}}, {"rotation_xyzw", {q.x(), q.y(), q.z(), q.w()}}};
}

Eigen::Isometry3d pose_from_json(const json& j, const std::string& path) {
  ObjectReader r(j, path);
  const auto t = r.numbers("translation_m", {0, 0, 0});
  const auto q = r.numbers("rotation_xyzw", {0, 0, 0, 1});
  r.finish();
  if (t.size() != 3) throw JsonError(path + ".translation_m: expected 3 numbers");
  if (q.size() != 4) throw JsonError(path + ".rotation_xyzw: expected 4 numbers (x, y, z, w)");
  Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
  const double n = quat.norm();
  if (std::abs(n - 1.0) > 1e-3) {
    throw JsonError(path + ".rotation_xyzw: not a unit quaternion (norm " + std::to_string(n) + ")");
  }
  quat.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = quat.toRotationMatrix();
  T.translation() = Eigen::Vector3d(t[0], t[1], t[2]);
  return T;
}

}  // namespace

nlohmann::json to_json(const Calibration& c) {
  json cam = {{"width", c.camera.width}, {"height", c.camera.height}, {"fx", c.camera.fx},
              {"fy", c.camera.fy},       {"cx", c.camera.cx},         {"cy", c.camera.cy},
              {"distortion", c.camera.distortion}};
  json j = {{"camera", cam},
            {"depth_scale", c.depth_scale},
            {"T_body_camera", pose_to_json(c.T_body_camera)},
            {"T_body_imu", pose_to_json(c.T_body_imu)},
            {"wheel_radius_m", c.wheel_radius_m},
            {"track_width_m", c.track_width_m},
            {"wheel_speed_noise_radps", c.wheel_speed_noise_radps},
            {"imu",
             {{"gyro_noise_density", c.imu.gyro_noise_density},
              {"gyro_random_walk", c.imu.gyro_random_walk},
              {"accel_noise_density", c.imu.accel_noise_density},
              {"accel_random_walk", c.imu.accel_random_walk}}},
            {"camera_imu_time_offset_s", c.camera_imu_time_offset_s}};
  if (c.encoder_ticks_per_rev) j["encoder_ticks_per_rev"] = *c.encoder_ticks_per_rev;
  return j;
}

Calibration calibration_from_json(const nlohmann::json& j) {
  Calibration c;
  ObjectReader r(j, "calibration");
  if (const json* cam = r.object("camera")) {
    ObjectReader rc(*cam, "calibration.camera");
    c.camera.width = rc.integer("width", c.camera.width);
    c.camera.height = rc.integer("height", c.camera.height);
    if (c.camera.width <= 0 || c.camera.height <= 0) {
      throw JsonError("calibration.camera: width and height must be > 0");
    }
    c.camera.fx = rc.positive("fx", c.camera.fx);
    c.camera.fy = rc.positive("fy", c.camera.fy);
    c.camera.cx = rc.number("cx", c.camera.cx);
    c.camera.cy = rc.number("cy", c.camera.cy);
    c.camera.distortion = rc.numbers("distortion", c.camera.distortion);
    const auto n = c.camera.distortion.size();
    if (n != 0 && n != 4 && n != 5) {
      throw JsonError("calibration.camera.distortion: expected 0, 4 or 5 numbers (k1 k2 p1 p2 [k3])");
    }
    rc.finish();
  }
  c.depth_scale = r.positive("depth_scale", c.depth_scale);
  if (const json* p = r.object("T_body_camera")) c.T_body_camera = pose_from_json(*p, "calibration.T_body_camera");
  if (const json* p = r.object("T_body_imu")) c.T_body_imu = pose_from_json(*p, "calibration.T_body_imu");
  c.wheel_radius_m = r.positive("wheel_radius_m", c.wheel_radius_m);
  c.track_width_m = r.positive("track_width_m", c.track_width_m);
  if (r.has("encoder_ticks_per_rev")) c.encoder_ticks_per_rev = r.positive("encoder_ticks_per_rev", 1.0);
  c.wheel_speed_noise_radps = r.positive("wheel_speed_noise_radps", c.wheel_speed_noise_radps);
  if (const json* imu = r.object("imu")) {
    ObjectReader ri(*imu, "calibration.imu");
    c.imu.gyro_noise_density = ri.positive("gyro_noise_density", c.imu.gyro_noise_density);
    c.imu.gyro_random_walk = ri.positive("gyro_random_walk", c.imu.gyro_random_walk);
    c.imu.accel_noise_density = ri.positive("accel_noise_density", c.imu.accel_noise_density);
    c.imu.accel_random_walk = ri.positive("accel_random_walk", c.imu.accel_random_walk);
    ri.finish();
  }
  c.camera_imu_time_offset_s = r.number("camera_imu_time_offset_s", c.camera_imu_time_offset_s);
  r.finish();
  return c;
}

}  // namespace api
