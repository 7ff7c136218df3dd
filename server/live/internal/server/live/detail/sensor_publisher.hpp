#pragma once
/// @file
/// Internal to dds_play, the live-input tests and the benchmark: a publisher of the RealSense ROS 2
/// driver's topics (sensor_msgs Image, CameraInfo, Imu, JointState in the ROS 2 wire layout) from
/// api:: samples. Includes Cyclone's headers (through server/dds/detail/types.hpp).

#include <cstdint>
#include <string>
#include <vector>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "server/dds/detail/types.hpp"

namespace server::live::detail {

namespace dds = server::dds::detail;

/// Topic names (ROS 2 names; "" leaves the stream out) and QoS of a SensorPublisher.
struct SensorPublisherOptions {
  std::uint32_t domain_id = 0;
  std::string cyclone_config;  ///< XML or file URI; empty: CYCLONEDDS_URI / Cyclone's defaults
  std::string ros_namespace = "robot";  ///< for relative names
  std::string color_topic = "/camera/color/image_raw";
  std::string depth_topic = "/camera/aligned_depth_to_color/image_raw";
  std::string camera_info_topic = "/camera/color/camera_info";
  std::string imu_topic = "/camera/imu";
  std::string wheels_topic = "/joint_states";
  std::string left_wheel_joint = "left_wheel_joint";
  std::string right_wheel_joint = "right_wheel_joint";
  std::string color_frame = "camera_color_optical_frame";
  std::string imu_frame = "camera_imu_optical_frame";
  bool reliable = true;           ///< ROS 2's default profile (reliable, keep-last 10)
  bool depth_as_float = false;    ///< depth as 32FC1 metres instead of 16UC1 millimetres
};

/// Depth in the encoding published: 16UC1 mm from kDepthU16 of any scale (rounded) or kDepthF32
/// (m), or 32FC1 m. Returns the encoding name; `out` gets the pixels, packed.
const char* encode_depth(const api::Image& depth, bool as_float, std::vector<std::uint8_t>& out);
/// The ROS encoding of a color image ("rgb8", "bgr8", "mono8").
const char* color_encoding(api::PixelFormat format);

/// Messages over `image` / `k`; the message points into `image`'s pixels and `strings`.
void fill_image(const api::Image& image, const char* encoding, const std::uint8_t* pixels, std::size_t size,
                std::int64_t stamp_ns, const std::string& frame, dds::ImageMsg& out);
void fill_camera_info(const api::CameraIntrinsics& k, std::int64_t stamp_ns, const std::string& frame,
                      std::vector<double>& d_storage, dds::CameraInfoMsg& out);
void fill_imu(const api::ImuSample& s, std::int64_t stamp_ns, const std::string& frame, dds::ImuMsg& out);

class SensorPublisher {
 public:
  /// Throws server::dds::DdsError / std::invalid_argument.
  explicit SensorPublisher(SensorPublisherOptions options);
  SensorPublisher(const SensorPublisher&) = delete;
  SensorPublisher& operator=(const SensorPublisher&) = delete;

  /// Waits until the color writer (else the first writer there is) has a matched reader; false
  /// at the timeout.
  bool wait_for_subscriber(double timeout_s) const;

  /// A frame as the RealSense driver publishes it: color, aligned depth and CameraInfo, all with
  /// `stamp_ns`. Returns false when a write failed.
  bool publish_frame(const api::ImageFrame& frame, const api::CameraIntrinsics& k, std::int64_t stamp_ns);
  bool publish_imu(const api::ImuSample& s, std::int64_t stamp_ns);
  bool publish_wheels(const api::WheelSample& s, std::int64_t stamp_ns);
  /// Raw messages (the bad-input tests): any of the five streams.
  bool write_color(const dds::ImageMsg& m);
  bool write_depth(const dds::ImageMsg& m);
  bool write_camera_info(const dds::CameraInfoMsg& m);
  bool write_imu(const dds::ImuMsg& m);
  bool write_joint_state(const dds::JointStateMsg& m);

  const SensorPublisherOptions& options() const { return o_; }

 private:
  dds::Entity writer(const std::string& ros_topic, const dds_topic_descriptor_t* desc, dds::Entity& topic);
  bool write(const dds::Entity& w, const void* sample);
  const SensorPublisherOptions o_;
  dds::Participant participant_;
  dds::Entity color_topic_, depth_topic_, info_topic_, imu_topic_, wheels_topic_;
  dds::Entity color_, depth_, info_, imu_, wheels_;
  std::vector<std::uint8_t> depth_buffer_;
  std::vector<double> d_storage_;
};

}  // namespace server::live::detail
