#include "server/dds/detail/types.hpp"

#include <cmath>
#include <cstring>
#include <limits>

#include "server/dds/names.hpp"

namespace server::dds {

void validate_robot_name(std::string_view name) {
  auto bad = [&](const std::string& why) {
    throw std::invalid_argument("robot name \"" + std::string(name) + "\" " + why +
                                " (ROS 2 name tokens: letters, digits, '_', not starting with a digit, "
                                "separated by '/')");
  };
  if (name.empty()) bad("is empty");
  if (name.size() > 200) bad("is longer than 200 characters");
  std::size_t start = 0;
  while (start <= name.size()) {
    const std::size_t slash = name.find('/', start);
    const std::string_view token = name.substr(start, slash == std::string_view::npos ? std::string_view::npos
                                                                                       : slash - start);
    if (token.empty()) bad("has an empty token");
    if (token.front() >= '0' && token.front() <= '9') bad("has a token starting with a digit");
    for (char c : token) {
      const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
      if (!ok) bad(std::string("contains '") + c + "'");
    }
    if (slash == std::string_view::npos) break;
    start = slash + 1;
  }
}

std::string ros_topic_name(std::string_view robot_name, std::string_view leaf) {
  return "rt/" + std::string(robot_name) + "/" + std::string(leaf);
}

}  // namespace server::dds

namespace server::dds::detail {
namespace {

using nlohmann::json;

constexpr std::int32_t kRosDefaultDepth = 10;  // ROS 2's default QoS profile: keep-last 10

const TopicInfo kTopics[] = {
    {"pose", "geometry_msgs/msg/PoseStamped", &geometry_msgs_msg_dds__PoseStamped__desc,
     sizeof(PoseStampedMsg)},
    {"odom", "nav_msgs/msg/Odometry", &nav_msgs_msg_dds__Odometry__desc, sizeof(OdometryMsg)},
    {"slip", "robotd_msgs/msg/SlipStatus", &robotd_msgs_msg_dds__SlipStatus__desc, sizeof(SlipStatusMsg)},
    {"state", "robotd_msgs/msg/RobotState", &robotd_msgs_msg_dds__RobotState__desc, sizeof(RobotStateMsg)},
    {"cmd_vel", "geometry_msgs/msg/Twist", &geometry_msgs_msg_dds__Twist__desc, sizeof(TwistMsg)},
    {"goal_pose", "geometry_msgs/msg/PoseStamped", &geometry_msgs_msg_dds__PoseStamped__desc,
     sizeof(PoseStampedMsg)},
};

Qos make_qos(bool reliable, bool transient_local) {
  Qos q(dds_create_qos());
  if (reliable) dds_qset_reliability(q.get(), DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  else dds_qset_reliability(q.get(), DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, kRosDefaultDepth);
  dds_qset_durability(q.get(), transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  // Plain CDR (XCDR1), what rmw_cyclonedds_cpp writes and reads.
  const dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(q.get(), 1, &xcdr1);
  return q;
}

double finite_or_nan(double x) { return std::isfinite(x) ? x : std::numeric_limits<double>::quiet_NaN(); }

json nullable(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json time_json(const TimeMsg& t) { return {{"sec", t.sec}, {"nanosec", t.nanosec}}; }
json header_json(const std_msgs_msg_dds__Header_& h) {
  return {{"stamp", time_json(h.stamp)}, {"frame_id", h.frame_id ? h.frame_id : ""}};
}
json vec3_json(double x, double y, double z) { return {{"x", x}, {"y", y}, {"z", z}}; }
json pose_json(const geometry_msgs_msg_dds__Pose_& p) {
  return {{"position", vec3_json(p.position.x, p.position.y, p.position.z)},
          {"orientation",
           {{"x", p.orientation.x}, {"y", p.orientation.y}, {"z", p.orientation.z}, {"w", p.orientation.w}}}};
}
json twist_json(const TwistMsg& t) {
  return {{"linear", vec3_json(t.linear.x, t.linear.y, t.linear.z)},
          {"angular", vec3_json(t.angular.x, t.angular.y, t.angular.z)}};
}
json covariance_json(const double (&c)[36]) {
  json a = json::array();
  for (double v : c) a.push_back(v);
  return a;
}

}  // namespace

Entity& Entity::operator=(Entity&& o) noexcept {
  if (this != &o) {
    reset();
    e_ = o.e_;
    o.e_ = 0;
  }
  return *this;
}

void Entity::reset() {
  if (e_ > 0) dds_delete(e_);
  e_ = 0;
}

const TopicInfo& topic_info(Topic topic) { return kTopics[static_cast<std::size_t>(topic)]; }

std::optional<Topic> topic_from_leaf(std::string_view leaf) {
  for (Topic t : kAllTopics)
    if (leaf == topic_info(t).leaf) return t;
  return std::nullopt;
}

Qos endpoint_qos(Topic topic) {
  switch (topic) {
    case Topic::kState: return make_qos(true, true);
    case Topic::kCmdVel: return make_qos(false, false);  // best effort: matches any publisher
    default: return make_qos(true, false);
  }
}

Qos subscriber_qos(Topic topic) {
  switch (topic) {
    case Topic::kState: return make_qos(true, true);  // a late joiner gets the writer's history
    case Topic::kCmdVel: return make_qos(false, false);
    default: return make_qos(true, false);
  }
}

Qos publisher_qos(Topic /*topic*/) { return make_qos(true, false); }

Qos sensor_qos(bool reliable, std::int32_t depth) {
  Qos q = make_qos(reliable, false);
  dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, depth);
  return q;
}

std::string retcode_text(dds_return_t rc) {
  const char* s = dds_strretcode(rc);
  return s ? s : ("error " + std::to_string(rc));
}

Participant create_participant(std::uint32_t domain_id, const std::string& cyclone_config) {
  if (domain_id > 232) throw DdsError("DDS domain id " + std::to_string(domain_id) + " is out of range (0..232)");
  Participant p;
  const auto domain = static_cast<dds_domainid_t>(domain_id);
  if (!cyclone_config.empty()) {
    const dds_entity_t d = dds_create_domain(domain, cyclone_config.c_str());
    if (d < 0 && d != DDS_RETCODE_PRECONDITION_NOT_MET)  // PRECONDITION_NOT_MET: already configured
      throw DdsError("Cyclone DDS rejected the configuration for domain " + std::to_string(domain_id) +
                     " (" + retcode_text(d) + "); Cyclone's log above says which element");
    if (d > 0) p.domain = Entity(d);
  }
  const dds_entity_t pp = dds_create_participant(domain, nullptr, nullptr);
  if (pp < 0)
    throw DdsError("cannot create a DDS participant on domain " + std::to_string(domain_id) + " (" +
                   retcode_text(pp) + "); check CYCLONEDDS_URI / the dds configuration");
  p.participant = Entity(pp);
  return p;
}

TimeMsg to_ros_time(std::int64_t unix_ns) {
  TimeMsg t{};
  if (unix_ns < 0) unix_ns = 0;
  t.sec = static_cast<std::int32_t>(unix_ns / 1'000'000'000);
  t.nanosec = static_cast<std::uint32_t>(unix_ns % 1'000'000'000);
  return t;
}

std::int64_t from_ros_time(const TimeMsg& t) {
  return static_cast<std::int64_t>(t.sec) * 1'000'000'000 + static_cast<std::int64_t>(t.nanosec);
}

std::uint8_t goal_status_number(api::GoalStatus status) {
  switch (status) {
    case api::GoalStatus::kAccepted: return robotd_msgs_msg_RobotState_Constants_GOAL_STATUS_ACCEPTED;
    case api::GoalStatus::kActive: return robotd_msgs_msg_RobotState_Constants_GOAL_STATUS_EXECUTING;
    case api::GoalStatus::kSucceeded: return robotd_msgs_msg_RobotState_Constants_GOAL_STATUS_SUCCEEDED;
    case api::GoalStatus::kAborted: return robotd_msgs_msg_RobotState_Constants_GOAL_STATUS_ABORTED;
    case api::GoalStatus::kCanceled: return robotd_msgs_msg_RobotState_Constants_GOAL_STATUS_CANCELED;
  }
  return robotd_msgs_msg_RobotState_Constants_GOAL_STATUS_UNKNOWN;
}

std::uint8_t tracking_number(api::TrackingState tracking) {
  switch (tracking) {
    case api::TrackingState::kInitializing: return robotd_msgs_msg_RobotState_Constants_TRACKING_INITIALIZING;
    case api::TrackingState::kTracking: return robotd_msgs_msg_RobotState_Constants_TRACKING_TRACKING;
    case api::TrackingState::kLost: return robotd_msgs_msg_RobotState_Constants_TRACKING_LOST;
    case api::TrackingState::kRelocalized: return robotd_msgs_msg_RobotState_Constants_TRACKING_RELOCALIZED;
  }
  return robotd_msgs_msg_RobotState_Constants_TRACKING_INITIALIZING;
}

void fill_pose(const api::RobotState& st, std::int64_t unix_ns, StateStrings& s, PoseStampedMsg& out) {
  std::memset(&out, 0, sizeof out);
  out.header.stamp = to_ros_time(unix_ns);
  out.header.frame_id = s.map_frame.data();
  out.pose.position = {st.pose.x, st.pose.y, st.pose.z};
  out.pose.orientation = {st.pose.qx, st.pose.qy, st.pose.qz, st.pose.qw};
}

void fill_odom(const api::RobotState& st, std::int64_t unix_ns, StateStrings& s, OdometryMsg& out) {
  std::memset(&out, 0, sizeof out);  // covariances: all zero (no estimate yet; docs/dds.md)
  out.header.stamp = to_ros_time(unix_ns);
  out.header.frame_id = s.map_frame.data();
  out.child_frame_id = s.base_frame.data();
  out.pose.pose.position = {st.pose.x, st.pose.y, st.pose.z};
  out.pose.pose.orientation = {st.pose.qx, st.pose.qy, st.pose.qz, st.pose.qw};
  out.twist.twist.linear.x = st.velocity.linear_mps;
  out.twist.twist.angular.z = st.velocity.angular_radps;
}

void fill_state(const api::RobotState& st, std::uint64_t seq, std::int64_t unix_ns, StateStrings& s,
                RobotStateMsg& out) {
  std::memset(&out, 0, sizeof out);
  s.goal_id = st.goal ? st.goal->id : "";
  s.map_name = st.map_name;
  out.header.stamp = to_ros_time(unix_ns);
  out.header.frame_id = s.map_frame.data();
  out.name = s.name.data();
  out.seq = seq;
  out.mode = static_cast<std::uint8_t>(st.mode);
  out.x = st.pose.x;
  out.y = st.pose.y;
  out.yaw = st.pose.yaw;
  out.linear_mps = st.velocity.linear_mps;
  out.angular_radps = st.velocity.angular_radps;
  out.battery = finite_or_nan(st.battery);
  out.goal_id = s.goal_id.data();
  out.goal_status = st.goal ? goal_status_number(st.goal->status)
                            : static_cast<std::uint8_t>(robotd_msgs_msg_RobotState_Constants_GOAL_STATUS_UNKNOWN);
  out.tracking = tracking_number(st.tracking);
  out.estop = st.estop;
  out.map_name = s.map_name.data();
}

void fill_slip(const api::SlipPoint& p, std::int64_t unix_ns, StateStrings& s, SlipStatusMsg& out) {
  std::memset(&out, 0, sizeof out);
  out.header.stamp = to_ros_time(unix_ns);
  out.header.frame_id = s.base_frame.data();
  out.factor = p.factor;
  out.slipping = p.slipping;
  out.yaw_rate_difference_radps = p.yaw_rate_diff_radps;  // NaN when the pipeline does not compare them
}

CmdVelCheck check_cmd_vel(const TwistMsg& t) {
  for (double v : {t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z})
    if (!std::isfinite(v)) return CmdVelCheck::kNonFinite;
  if (std::abs(t.linear.x) > api::kMaxTeleopLinearMps || std::abs(t.angular.z) > api::kMaxTeleopAngularRadps)
    return CmdVelCheck::kOutOfRange;
  return CmdVelCheck::kOk;
}

double yaw_of(double qx, double qy, double qz, double qw) {
  return std::atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz));
}

GoalCheck check_goal_pose(const PoseStampedMsg& m, const std::string& map_frame, api::GoalRequest& out,
                          std::string& why) {
  const std::string frame = m.header.frame_id ? m.header.frame_id : "";
  if (frame != map_frame) {
    why = "goal_pose in frame \"" + frame + "\": only \"" + map_frame + "\" is accepted";
    return GoalCheck::kWrongFrame;
  }
  const auto& p = m.pose.position;
  const auto& q = m.pose.orientation;
  for (double v : {p.x, p.y, p.z, q.x, q.y, q.z, q.w}) {
    if (!std::isfinite(v)) {
      why = "goal_pose has a non-finite component";
      return GoalCheck::kInvalid;
    }
  }
  if (std::abs(p.x) > api::kMaxGoalCoordinateM || std::abs(p.y) > api::kMaxGoalCoordinateM) {
    why = "goal_pose position beyond 1e4 m";
    return GoalCheck::kInvalid;
  }
  const double norm = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
  if (std::abs(norm - 1.0) > 1e-3) {
    why = "goal_pose orientation is not a unit quaternion (|q| = " + std::to_string(norm) + ")";
    return GoalCheck::kInvalid;
  }
  out.x = p.x;
  out.y = p.y;
  out.yaw = yaw_of(q.x, q.y, q.z, q.w);
  return GoalCheck::kOk;
}

json sample_to_json(Topic topic, const void* sample) {
  switch (topic) {
    case Topic::kPose:
    case Topic::kGoalPose: {
      const auto& m = *static_cast<const PoseStampedMsg*>(sample);
      return {{"header", header_json(m.header)}, {"pose", pose_json(m.pose)}};
    }
    case Topic::kOdom: {
      const auto& m = *static_cast<const OdometryMsg*>(sample);
      return {{"header", header_json(m.header)},
              {"child_frame_id", m.child_frame_id ? m.child_frame_id : ""},
              {"pose", {{"pose", pose_json(m.pose.pose)}, {"covariance", covariance_json(m.pose.covariance)}}},
              {"twist", {{"twist", twist_json(m.twist.twist)}, {"covariance", covariance_json(m.twist.covariance)}}}};
    }
    case Topic::kSlip: {
      const auto& m = *static_cast<const SlipStatusMsg*>(sample);
      return {{"header", header_json(m.header)},
              {"factor", m.factor},
              {"slipping", m.slipping},
              {"yaw_rate_difference_radps", nullable(m.yaw_rate_difference_radps)}};
    }
    case Topic::kState: {
      const auto& m = *static_cast<const RobotStateMsg*>(sample);
      return {{"header", header_json(m.header)},
              {"name", m.name ? m.name : ""},
              {"seq", m.seq},
              {"mode", m.mode},
              {"x", m.x},
              {"y", m.y},
              {"yaw", m.yaw},
              {"linear_mps", m.linear_mps},
              {"angular_radps", m.angular_radps},
              {"battery", nullable(m.battery)},
              {"goal_id", m.goal_id ? m.goal_id : ""},
              {"goal_status", m.goal_status},
              {"tracking", m.tracking},
              {"estop", m.estop},
              {"map_name", m.map_name ? m.map_name : ""}};
    }
    case Topic::kCmdVel: return twist_json(*static_cast<const TwistMsg*>(sample));
  }
  return json::object();
}

}  // namespace server::dds::detail
