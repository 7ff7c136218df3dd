#pragma once
/// @file
/// server::live::Source: a live sensor input (issue 11) behind the sample types the engine
/// takes. Two implementations, built by their factories: ROS 2 topics over Cyclone DDS
/// (`create_ros2_source`) and a V4L2 camera through OpenCV (`create_v4l2_source`). Neither
/// Cyclone nor OpenCV headers are included here. Samples leave through a SampleSink, on the
/// source's threads (Cyclone's listener threads, the capture threads), stamped on robotd's clock.

#include <functional>
#include <memory>
#include <string>

#include "api/calibration.hpp"
#include "api/samples.hpp"
#include "server/live/health.hpp"

namespace server::live {

/// Where a source's samples go. Every callback may be empty; none may block for long.
struct SampleSink {
  std::function<void(const api::ImageFrame&)> frame;
  std::function<void(const api::ImuSample&)> imu;
  std::function<void(const api::WheelSample&)> wheels;
  /// New camera intrinsics (the first CameraInfo, or one that differs from the last), called
  /// before the first frame that uses them.
  std::function<void(const api::CameraIntrinsics&)> intrinsics;
};

/// robotd's clock (steady nanoseconds, drive::steady_now in the daemon); tests fake it.
using Clock = std::function<api::Time()>;

struct Ros2SourceOptions {
  std::uint32_t domain_id = 0;  ///< DDS domain (dds.domain_id)
  std::string cyclone_config;   ///< Cyclone XML or file URI (dds.config); empty: CYCLONEDDS_URI / defaults
  /// Namespace for relative topic names (dds.robot_name): "camera/imu" -> /<namespace>/camera/imu.
  std::string ros_namespace = "robot";
  /// ROS 2 topic names; "" switches the stream off (color cannot be off). An absolute name
  /// ("/camera/...") is taken as it is, a relative one under /<ros_namespace>/.
  std::string color_topic = "/camera/color/image_raw";
  std::string depth_topic = "/camera/aligned_depth_to_color/image_raw";
  std::string camera_info_topic = "/camera/color/camera_info";
  std::string imu_topic = "/camera/imu";
  std::string wheels_topic = "/joint_states";
  std::string left_wheel_joint = "left_wheel_joint";    ///< JointState name of the left wheel
  std::string right_wheel_joint = "right_wheel_joint";  ///< JointState name of the right wheel
  bool reliable = false;  ///< reliable readers (false: best effort, which matches every publisher)
  double pair_tolerance_s = 0.015;  ///< color-depth pairing (s)
  double max_stamp_age_s = 1.0;     ///< (s) older stamps are rejected (kStampStale)
  double max_stamp_lead_s = 0.5;    ///< (s) stamps further ahead are rejected (kStampFuture)
  double stream_timeout_s = 0.5;    ///< (s) a stream silent for this long is down
  /// Intrinsics used when camera_info_topic is "" (the calibration file's); with a camera_info
  /// topic, images wait (rejected kNoCameraInfo) until the first CameraInfo arrives.
  api::CameraIntrinsics intrinsics;
};

struct V4l2SourceOptions {
  std::string color_device = "/dev/video0";  ///< the color node (V4L2 capture)
  std::string depth_device;  ///< the RealSense depth node (Z16); "": no depth
  int width = 640;           ///< requested size (px); must equal the intrinsics' size
  int height = 480;
  double fps = 30.0;
  double depth_scale = 1000.0;  ///< Z16 units per metre (RealSense: 1 mm units -> 1000)
  /// The depth node's image is registered to color pixel for pixel (the source does not register
  /// it). Required with a depth_device: a RealSense's Z16 node is not (docs/hardware.md).
  bool depth_registered = false;
  double pair_tolerance_s = 0.02;
  double stream_timeout_s = 0.5;
  api::CameraIntrinsics intrinsics;  ///< from the calibration file (V4L2 carries none)
};

class Source {
 public:
  virtual ~Source() = default;
  /// Opens the devices / subscriptions and starts delivering. "" on success, else why not (a
  /// missing /dev/video node, no DDS participant).
  virtual std::string start() = 0;
  /// Stops delivering; when it returns no sink callback runs any more. Idempotent.
  virtual void stop() = 0;
  virtual HealthSnapshot health() const = 0;
  /// "ros2" / "v4l2".
  virtual const char* type() const = 0;
};

/// Throws std::invalid_argument on bad options (an invalid topic name, a non-positive tolerance).
std::unique_ptr<Source> create_ros2_source(Ros2SourceOptions options, SampleSink sink, Clock clock);
std::unique_ptr<Source> create_v4l2_source(V4l2SourceOptions options, SampleSink sink, Clock clock);

/// The DDS topic of a ROS 2 topic name: "/camera/imu" -> "rt/camera/imu"; a relative name goes
/// under /<ros_namespace>/. Throws std::invalid_argument for a name that is not a ROS 2 name
/// (empty tokens, characters other than letters, digits, '_' and '/', a token starting with a digit).
std::string dds_topic_name(const std::string& ros_topic, const std::string& ros_namespace);

}  // namespace server::live
