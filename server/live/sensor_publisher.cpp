#include "server/live/detail/sensor_publisher.hpp"

#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

#include "server/dds/names.hpp"
#include "server/live/source.hpp"

namespace server::live::detail {

const char* color_encoding(api::PixelFormat f) {
  switch (f) {
    case api::PixelFormat::kRgb8: return "rgb8";
    case api::PixelFormat::kBgr8: return "bgr8";
    case api::PixelFormat::kMono8: return "mono8";
    default: return "";
  }
}

const char* encode_depth(const api::Image& depth, bool as_float, std::vector<std::uint8_t>& out) {
  const std::size_t n = static_cast<std::size_t>(depth.width) * static_cast<std::size_t>(depth.height);
  out.resize(n * (as_float ? 4 : 2));
  for (int r = 0; r < depth.height; ++r) {
    const std::uint8_t* row = depth.data->data() + static_cast<std::size_t>(r) * depth.step;
    for (int c = 0; c < depth.width; ++c) {
      double m = 0.0;  // metres
      if (depth.format == api::PixelFormat::kDepthU16) {
        std::uint16_t v;
        std::memcpy(&v, row + 2 * c, 2);
        m = v / depth.depth_scale;
      } else {
        float v;
        std::memcpy(&v, row + 4 * c, 4);
        m = std::isfinite(v) ? v : 0.0;
      }
      const std::size_t i = static_cast<std::size_t>(r) * static_cast<std::size_t>(depth.width) + static_cast<std::size_t>(c);
      if (as_float) {
        const float f = static_cast<float>(m);
        std::memcpy(out.data() + 4 * i, &f, 4);
      } else {
        const auto mm = static_cast<std::uint16_t>(std::clamp(std::lround(m * 1000.0), 0L, 65535L));
        std::memcpy(out.data() + 2 * i, &mm, 2);
      }
    }
  }
  return as_float ? "32FC1" : "16UC1";
}

void fill_image(const api::Image& image, const char* encoding, const std::uint8_t* pixels, std::size_t size,
                std::int64_t stamp_ns, const std::string& frame, dds::ImageMsg& out) {
  std::memset(&out, 0, sizeof out);
  out.header.stamp = dds::to_ros_time(stamp_ns);
  out.header.frame_id = const_cast<char*>(frame.c_str());
  out.width = static_cast<std::uint32_t>(image.width);
  out.height = static_cast<std::uint32_t>(image.height);
  out.encoding = const_cast<char*>(encoding);
  out.is_bigendian = 0;
  out.step = static_cast<std::uint32_t>(size / static_cast<std::size_t>(image.height));
  out.data._buffer = const_cast<std::uint8_t*>(pixels);
  out.data._length = static_cast<std::uint32_t>(size);
  out.data._maximum = static_cast<std::uint32_t>(size);
  out.data._release = false;
}

void fill_camera_info(const api::CameraIntrinsics& k, std::int64_t stamp_ns, const std::string& frame,
                      std::vector<double>& d, dds::CameraInfoMsg& out) {
  std::memset(&out, 0, sizeof out);
  out.header.stamp = dds::to_ros_time(stamp_ns);
  out.header.frame_id = const_cast<char*>(frame.c_str());
  out.width = static_cast<std::uint32_t>(k.width);
  out.height = static_cast<std::uint32_t>(k.height);
  out.distortion_model = const_cast<char*>("plumb_bob");
  d = k.distortion;
  d.resize(5, 0.0);
  out.d._buffer = d.data();
  out.d._length = out.d._maximum = 5;
  const double K[9] = {k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1};
  const double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const double P[12] = {k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0};
  std::memcpy(out.k, K, sizeof K);
  std::memcpy(out.r, R, sizeof R);
  std::memcpy(out.p, P, sizeof P);
}

void fill_imu(const api::ImuSample& s, std::int64_t stamp_ns, const std::string& frame, dds::ImuMsg& out) {
  std::memset(&out, 0, sizeof out);
  out.header.stamp = dds::to_ros_time(stamp_ns);
  out.header.frame_id = const_cast<char*>(frame.c_str());
  out.orientation_covariance[0] = -1.0;  // no orientation (as the RealSense driver)
  out.orientation.w = 1.0;
  out.angular_velocity = {s.gyro_radps.x(), s.gyro_radps.y(), s.gyro_radps.z()};
  out.linear_acceleration = {s.accel_mps2.x(), s.accel_mps2.y(), s.accel_mps2.z()};
}

SensorPublisher::SensorPublisher(SensorPublisherOptions o) : o_(std::move(o)) {
  participant_ = dds::create_participant(o_.domain_id, o_.cyclone_config);
  color_ = writer(o_.color_topic, &sensor_msgs_msg_dds__Image__desc, color_topic_);
  depth_ = writer(o_.depth_topic, &sensor_msgs_msg_dds__Image__desc, depth_topic_);
  info_ = writer(o_.camera_info_topic, &sensor_msgs_msg_dds__CameraInfo__desc, info_topic_);
  imu_ = writer(o_.imu_topic, &sensor_msgs_msg_dds__Imu__desc, imu_topic_);
  wheels_ = writer(o_.wheels_topic, &sensor_msgs_msg_dds__JointState__desc, wheels_topic_);
}

dds::Entity SensorPublisher::writer(const std::string& ros_topic, const dds_topic_descriptor_t* desc, dds::Entity& topic) {
  if (ros_topic.empty()) return {};
  const std::string name = dds_topic_name(ros_topic, o_.ros_namespace);
  const dds_entity_t t = dds_create_topic(participant_.participant.get(), desc, name.c_str(), nullptr, nullptr);
  if (t < 0) throw server::dds::DdsError("cannot create DDS topic " + name + ": " + dds::retcode_text(t));
  topic = dds::Entity(t);
  const dds::Qos q = dds::sensor_qos(o_.reliable, 10);
  const dds_entity_t w = dds_create_writer(participant_.participant.get(), t, q.get(), nullptr);
  if (w < 0) throw server::dds::DdsError("cannot create the DDS writer on " + name + ": " + dds::retcode_text(w));
  return dds::Entity(w);
}

bool SensorPublisher::wait_for_subscriber(double timeout_s) const {
  const dds::Entity* w = nullptr;
  for (const dds::Entity* e : {&color_, &depth_, &info_, &imu_, &wheels_})
    if (!w && *e) w = e;
  if (!w) return false;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    dds_publication_matched_status_t st{};
    dds_get_publication_matched_status(w->get(), &st);
    if (st.current_count > 0) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

bool SensorPublisher::write(const dds::Entity& w, const void* sample) {
  if (!w) return true;
  return dds_write(w.get(), sample) >= 0;
}

bool SensorPublisher::publish_frame(const api::ImageFrame& f, const api::CameraIntrinsics& k, std::int64_t stamp_ns) {
  bool ok = true;
  if (info_) {
    dds::CameraInfoMsg m;
    fill_camera_info(k, stamp_ns, o_.color_frame, d_storage_, m);
    ok = write(info_, &m) && ok;
  }
  if (color_ && !f.color.empty()) {
    dds::ImageMsg m;
    const std::size_t size = f.color.step * static_cast<std::size_t>(f.color.height);
    fill_image(f.color, color_encoding(f.color.format), f.color.data->data(), size, stamp_ns, o_.color_frame, m);
    ok = write(color_, &m) && ok;
  }
  if (depth_ && !f.depth.empty()) {
    const char* enc = encode_depth(f.depth, o_.depth_as_float, depth_buffer_);
    dds::ImageMsg m;
    fill_image(f.depth, enc, depth_buffer_.data(), depth_buffer_.size(), stamp_ns, o_.color_frame, m);
    ok = write(depth_, &m) && ok;
  }
  return ok;
}

bool SensorPublisher::publish_imu(const api::ImuSample& s, std::int64_t stamp_ns) {
  dds::ImuMsg m;
  fill_imu(s, stamp_ns, o_.imu_frame, m);
  return write(imu_, &m);
}

bool SensorPublisher::publish_wheels(const api::WheelSample& s, std::int64_t stamp_ns) {
  dds::JointStateMsg m;
  std::memset(&m, 0, sizeof m);
  m.header.stamp = dds::to_ros_time(stamp_ns);
  m.header.frame_id = const_cast<char*>("");
  char* names[2] = {const_cast<char*>(o_.left_wheel_joint.c_str()), const_cast<char*>(o_.right_wheel_joint.c_str())};
  double pos[2] = {s.left_rad, s.right_rad};
  m.name._buffer = names;
  m.name._length = m.name._maximum = 2;
  m.position._buffer = pos;
  m.position._length = m.position._maximum = 2;
  return write(wheels_, &m);
}

bool SensorPublisher::write_color(const dds::ImageMsg& m) { return write(color_, &m); }
bool SensorPublisher::write_depth(const dds::ImageMsg& m) { return write(depth_, &m); }
bool SensorPublisher::write_camera_info(const dds::CameraInfoMsg& m) { return write(info_, &m); }
bool SensorPublisher::write_imu(const dds::ImuMsg& m) { return write(imu_, &m); }
bool SensorPublisher::write_joint_state(const dds::JointStateMsg& m) { return write(wheels_, &m); }

}  // namespace server::live::detail
