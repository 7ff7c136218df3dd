#pragma once
/// @file
/// Internal to server_dds, dds_echo, the DDS tests and the benchmark: the idlc-generated types
/// (api/dds/*.idl), the topic table with each topic's QoS, RAII for Cyclone entities, and the
/// conversions between api:: messages, the wire types and JSON. Includes Cyclone's headers; keep it
/// out of widely included headers (server/dds/bridge.hpp does not include it).

#include <dds/dds.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "api/messages.hpp"
#include "builtin_interfaces.h"
#include "geometry_msgs.h"
#include "nav_msgs.h"
#include "robotd_msgs.h"
#include "sensor_msgs.h"
#include "std_msgs.h"

namespace server::dds::detail {

using TimeMsg = builtin_interfaces_msg_dds__Time_;
using PoseStampedMsg = geometry_msgs_msg_dds__PoseStamped_;
using TwistMsg = geometry_msgs_msg_dds__Twist_;
using OdometryMsg = nav_msgs_msg_dds__Odometry_;
using RobotStateMsg = robotd_msgs_msg_dds__RobotState_;
using SlipStatusMsg = robotd_msgs_msg_dds__SlipStatus_;
// sensor_msgs (the ros2 source reads them, dds_play writes them; server/live).
using ImageMsg = sensor_msgs_msg_dds__Image_;
using CameraInfoMsg = sensor_msgs_msg_dds__CameraInfo_;
using ImuMsg = sensor_msgs_msg_dds__Imu_;
using JointStateMsg = sensor_msgs_msg_dds__JointState_;

/// Owns one Cyclone entity (participant, domain, topic, reader, writer...); dds_delete on reset.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t e) : e_(e) {}
  Entity(Entity&& o) noexcept : e_(o.e_) { o.e_ = 0; }
  Entity& operator=(Entity&& o) noexcept;
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  ~Entity() { reset(); }
  void reset();
  dds_entity_t get() const { return e_; }
  explicit operator bool() const { return e_ > 0; }

 private:
  dds_entity_t e_ = 0;
};

struct QosDeleter {
  void operator()(dds_qos_t* q) const { dds_delete_qos(q); }
};
using Qos = std::unique_ptr<dds_qos_t, QosDeleter>;

/// Every topic of the bridge. The first four robotd writes, the last two it reads.
enum class Topic : std::uint8_t { kPose, kOdom, kSlip, kState, kCmdVel, kGoalPose };
inline constexpr Topic kAllTopics[] = {Topic::kPose, Topic::kOdom, Topic::kSlip,
                                       Topic::kState, Topic::kCmdVel, Topic::kGoalPose};

struct TopicInfo {
  const char* leaf;      ///< "pose": the DDS topic is rt/<robot_name>/<leaf>
  const char* ros_type;  ///< "geometry_msgs/msg/PoseStamped"
  const dds_topic_descriptor_t* descriptor;  ///< its m_typename is the DDS type name
  std::size_t sample_size;                   ///< sizeof the generated struct
};
const TopicInfo& topic_info(Topic topic);
std::optional<Topic> topic_from_leaf(std::string_view leaf);

/// The QoS of robotd's endpoint on `topic` (writer for pose/odom/slip/state, reader for cmd_vel
/// and goal_pose): docs/dds.md's table.
Qos endpoint_qos(Topic topic);
/// The QoS an external subscriber (dds_echo, tests) uses to match robotd's writer on `topic`
/// and get everything it offers (transient-local for state).
Qos subscriber_qos(Topic topic);
/// The QoS an external publisher (tests) uses for cmd_vel / goal_pose (ROS 2 default profile).
Qos publisher_qos(Topic topic);
/// The QoS of a sensor stream (server/live's readers, dds_play's writers): keep-last `depth`,
/// volatile, XCDR1; reliable or best effort.
Qos sensor_qos(bool reliable, std::int32_t depth);

/// Cyclone's text for a return code.
std::string retcode_text(dds_return_t rc);

/// A participant, with the domain entity when this call configured the domain.
struct Participant {
  Entity domain;  ///< set when `cyclone_config` was given and this call created the domain
  Entity participant;
};
/// Creates a participant on `domain_id`. A non-empty `cyclone_config` (XML or file URI, as in
/// CYCLONEDDS_URI) configures the domain first (if the process has not done so already). Throws
/// server::dds::DdsError with Cyclone's reason.
Participant create_participant(std::uint32_t domain_id, const std::string& cyclone_config);

/// Unix nanoseconds <-> builtin_interfaces/Time (negative times clamp to 0).
TimeMsg to_ros_time(std::int64_t unix_ns);
std::int64_t from_ros_time(const TimeMsg& t);

/// Numbers on the wire (robotd_msgs.idl RobotState_Constants).
std::uint8_t goal_status_number(api::GoalStatus status);
std::uint8_t tracking_number(api::TrackingState tracking);

/// Strings the wire structs point into; must outlive the dds_write of the filled message.
struct StateStrings {
  std::string map_frame;
  std::string base_frame;
  std::string name;
  std::string goal_id;
  std::string map_name;
};

/// Fill wire messages from a RobotState stamped `unix_ns`; char* fields point into `s`.
void fill_pose(const api::RobotState& state, std::int64_t unix_ns, StateStrings& s, PoseStampedMsg& out);
void fill_odom(const api::RobotState& state, std::int64_t unix_ns, StateStrings& s, OdometryMsg& out);
void fill_state(const api::RobotState& state, std::uint64_t seq, std::int64_t unix_ns, StateStrings& s,
                RobotStateMsg& out);
void fill_slip(const api::SlipPoint& point, std::int64_t unix_ns, StateStrings& s, SlipStatusMsg& out);

/// Why a cmd_vel is refused before the arbiter (the arbiter itself clamps to the drive limits).
enum class CmdVelCheck : std::uint8_t { kOk, kNonFinite, kOutOfRange };
/// Same bounds as the REST decoder (api::kMaxTeleopLinearMps, api::kMaxTeleopAngularRadps) on
/// linear.x and angular.z; every component must be finite (the others are ignored: differential
/// drive).
CmdVelCheck check_cmd_vel(const TwistMsg& twist);

/// Why a goal_pose is refused.
enum class GoalCheck : std::uint8_t { kOk, kWrongFrame, kInvalid };
/// header.frame_id must equal `map_frame`; position finite with |x|, |y| <= api::kMaxGoalCoordinateM;
/// the orientation a unit quaternion (|q| within 1e-3 of 1). On kOk `out` holds x, y and the yaw.
/// `why` gets a sentence on failure.
GoalCheck check_goal_pose(const PoseStampedMsg& msg, const std::string& map_frame, api::GoalRequest& out,
                          std::string& why);

/// Yaw (rad) of a quaternion about z, in (-pi, pi].
double yaw_of(double qx, double qy, double qz, double qw);

/// Takes every sample `reader` holds, in batches of Cyclone's loaned buffers, calling
/// `handle(const Msg&)` for each valid one (listener callbacks of the bridge and the ros2 source).
template <class Msg, class Handle>
void take_all(dds_entity_t reader, Handle&& handle) {
  constexpr std::size_t kBatch = 16;
  for (;;) {
    void* samples[kBatch] = {};  // null: Cyclone lends its buffers
    dds_sample_info_t infos[kBatch];
    const dds_return_t n = dds_take(reader, samples, infos, kBatch, kBatch);
    if (n <= 0) return;
    for (dds_return_t i = 0; i < n; ++i)
      if (infos[i].valid_data) handle(*static_cast<const Msg*>(samples[i]));
    dds_return_loan(reader, samples, n);
  }
}

/// JSON of a sample of `topic` (`sample` points to the generated struct): the ROS message's fields
/// by name (NaN -> null).
nlohmann::json sample_to_json(Topic topic, const void* sample);

}  // namespace server::dds::detail
