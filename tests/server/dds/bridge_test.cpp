// server::dds::Bridge with real Cyclone participants on the loopback interface, in one process:
// what it publishes (type and topic names, QoS, values), what it does with cmd_vel and goal_pose
// (the arbiter's clamping, rejections counted), transient-local state for a late joiner, and a bad
// Cyclone configuration. Generous waits, no timing assertions.

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <mutex>
#include <vector>

#include "dds_test_util.hpp"
#include "server/command_arbiter.hpp"
#include "server/state_bus.hpp"

namespace {

using namespace dds_test;
using server::dds::Bridge;
using server::dds::BridgeOptions;
using server::dds::DdsError;
using Topic = server::dds::detail::Topic;

api::Time steady_now() {
  return api::Time::from_ns(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                std::chrono::steady_clock::now().time_since_epoch())
                                .count());
}

std::int64_t unix_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// A StateBus, an arbiter recording its decisions, goals recorded, and a bridge on them.
struct Rig {
  explicit Rig(const std::string& base, server::ArbiterOptions ao = {})
      : name(unique_name(base)),
        arbiter(ao, [this](const server::ArbiterDecision& d) {
          std::lock_guard lock(mutex);
          decisions.push_back(d);
        }, steady_now) {
    BridgeOptions o;
    o.domain_id = test_domain();
    o.robot_name = name;
    o.clock = steady_now;
    bridge = std::make_unique<Bridge>(o, bus, arbiter, [this](const api::GoalRequest& g) {
      std::lock_guard lock(mutex);
      goals.push_back(g);
      return std::string();
    });
  }
  std::vector<server::ArbiterDecision> teleop_decisions() {
    std::lock_guard lock(mutex);
    std::vector<server::ArbiterDecision> out;
    for (const auto& d : decisions)
      if (d.source == api::CommandSource::kTeleop) out.push_back(d);
    return out;
  }
  std::size_t goal_count() {
    std::lock_guard lock(mutex);
    return goals.size();
  }

  std::string name;
  std::mutex mutex;
  std::vector<server::ArbiterDecision> decisions;
  std::vector<api::GoalRequest> goals;
  server::StateBus bus;
  server::CommandArbiter arbiter;
  std::unique_ptr<Bridge> bridge;
};

api::RobotState sample_state(double x) {
  api::RobotState s;
  s.stamp = steady_now();
  s.pose.x = x;
  s.pose.y = -2.0;
  s.pose.z = 0.0;
  s.pose.yaw = 0.5;
  s.pose.qz = std::sin(0.25);
  s.pose.qw = std::cos(0.25);
  s.velocity = {0.3, -0.1};
  s.tracking = api::TrackingState::kLost;
  s.mode = api::RobotMode::kMoving;
  s.goal = api::GoalProgress{"g-3", api::GoalStatus::kActive};
  s.map_name = "in_ge_quad";
  return s;  // battery: NaN (unknown)
}

class BridgeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { use_loopback(); }
};

TEST_F(BridgeTest, StateReachesAReaderWithTheRos2TypeAndTopicNamesAndQos) {
  Rig rig("state");
  Sub state(test_domain(), rig.name, Topic::kState);
  ASSERT_TRUE(state.ok());
  ASSERT_TRUE(state.wait_matched());
  rig.bus.publish_state(sample_state(1.5));
  const auto got = state.wait_for(1);
  ASSERT_EQ(got.size(), 1u);
  const json& j = got[0];
  EXPECT_EQ(j["name"], rig.name);
  EXPECT_EQ(j["seq"], 1);
  EXPECT_EQ(j["mode"], 2);  // RobotMode MOVING
  EXPECT_DOUBLE_EQ(j["x"].get<double>(), 1.5);
  EXPECT_DOUBLE_EQ(j["y"].get<double>(), -2.0);
  EXPECT_DOUBLE_EQ(j["yaw"].get<double>(), 0.5);
  EXPECT_TRUE(j["battery"].is_null());  // NaN on the wire
  EXPECT_EQ(j["goal_id"], "g-3");
  EXPECT_EQ(j["goal_status"], 2);  // action_msgs EXECUTING
  EXPECT_EQ(j["tracking"], 2);     // LOST
  EXPECT_EQ(j["map_name"], "in_ge_quad");
  EXPECT_EQ(j["header"]["frame_id"], "map");

  auto ep = state.matched_writer();
  ASSERT_NE(ep, nullptr);
  EXPECT_STREQ(ep->topic_name, ("rt/" + rig.name + "/state").c_str());
  EXPECT_STREQ(ep->type_name, "robotd_msgs::msg::dds_::RobotState_");
  dds_reliability_kind_t rel{};
  dds_duration_t block = 0;
  ASSERT_TRUE(dds_qget_reliability(ep->qos, &rel, &block));
  EXPECT_EQ(rel, DDS_RELIABILITY_RELIABLE);
  dds_durability_kind_t dur{};
  ASSERT_TRUE(dds_qget_durability(ep->qos, &dur));
  EXPECT_EQ(dur, DDS_DURABILITY_TRANSIENT_LOCAL);
}

TEST_F(BridgeTest, PoseAndOdomCarryTheStateWithUnixStamps) {
  Rig rig("pose");
  Sub pose(test_domain(), rig.name, Topic::kPose);
  Sub odom(test_domain(), rig.name, Topic::kOdom);
  ASSERT_TRUE(pose.wait_matched());
  ASSERT_TRUE(odom.wait_matched());
  const std::int64_t before = unix_now_ns();
  rig.bus.publish_state(sample_state(4.0));
  const auto p = pose.wait_for(1);
  const auto o = odom.wait_for(1);
  ASSERT_EQ(p.size(), 1u);
  ASSERT_EQ(o.size(), 1u);
  EXPECT_DOUBLE_EQ(p[0]["pose"]["position"]["x"].get<double>(), 4.0);
  EXPECT_DOUBLE_EQ(p[0]["pose"]["orientation"]["z"].get<double>(), std::sin(0.25));
  EXPECT_DOUBLE_EQ(p[0]["pose"]["orientation"]["w"].get<double>(), std::cos(0.25));
  EXPECT_EQ(p[0]["header"]["frame_id"], "map");
  const std::int64_t stamp = p[0]["header"]["stamp"]["sec"].get<std::int64_t>() * 1'000'000'000 +
                             p[0]["header"]["stamp"]["nanosec"].get<std::int64_t>();
  EXPECT_NEAR(static_cast<double>(stamp - before) * 1e-9, 0.0, 1.0);  // Unix time, not steady
  EXPECT_EQ(o[0]["child_frame_id"], "base_link");
  EXPECT_DOUBLE_EQ(o[0]["twist"]["twist"]["linear"]["x"].get<double>(), 0.3);
  EXPECT_DOUBLE_EQ(o[0]["twist"]["twist"]["angular"]["z"].get<double>(), -0.1);
  EXPECT_EQ(o[0]["pose"]["covariance"].size(), 36u);

  auto ep = pose.matched_writer();
  ASSERT_NE(ep, nullptr);
  EXPECT_STREQ(ep->topic_name, ("rt/" + rig.name + "/pose").c_str());
  EXPECT_STREQ(ep->type_name, "geometry_msgs::msg::dds_::PoseStamped_");
  dds_history_kind_t hist{};
  std::int32_t depth = 0;
  ASSERT_TRUE(dds_qget_history(ep->qos, &hist, &depth));
  EXPECT_EQ(hist, DDS_HISTORY_KEEP_LAST);
  EXPECT_EQ(depth, 10);
  auto oep = odom.matched_writer();
  ASSERT_NE(oep, nullptr);
  EXPECT_STREQ(oep->type_name, "nav_msgs::msg::dds_::Odometry_");
}

TEST_F(BridgeTest, CmdVelReachesTheArbiterAndIsClampedAndCountedLikeRest) {
  Rig rig("cmdvel");  // arbiter limits 1 m/s, 2 rad/s
  Pub cmd(test_domain(), rig.name, Topic::kCmdVel);
  ASSERT_TRUE(cmd.wait_matched());
  ASSERT_TRUE(cmd.twist(0.4, 0.2));
  ASSERT_TRUE(wait_until([&] { return rig.teleop_decisions().size() >= 1; }, 5000ms));
  auto d = rig.teleop_decisions();
  EXPECT_DOUBLE_EQ(d.back().linear_mps, 0.4);
  EXPECT_DOUBLE_EQ(d.back().angular_radps, 0.2);
  EXPECT_FALSE(d.back().clamped);

  ASSERT_TRUE(cmd.twist(3.0, -4.0));  // within the REST decoder's bounds, above the drive's limits
  ASSERT_TRUE(wait_until([&] { return rig.teleop_decisions().size() >= 2; }, 5000ms));
  d = rig.teleop_decisions();
  EXPECT_DOUBLE_EQ(d.back().linear_mps, 1.0);
  EXPECT_DOUBLE_EQ(d.back().angular_radps, -2.0);
  EXPECT_TRUE(d.back().clamped);
  EXPECT_EQ(rig.arbiter.counters().clamped, 1u);
  EXPECT_EQ(rig.arbiter.counters().teleop_messages, 2u);
  EXPECT_EQ(rig.bridge->counters().cmd_vel_accepted, 2u);
}

TEST_F(BridgeTest, CmdVelWithNanOrHugeValuesIsRejectedAndCounted) {
  Rig rig("cmdbad");
  Pub cmd(test_domain(), rig.name, Topic::kCmdVel);
  ASSERT_TRUE(cmd.wait_matched());
  ASSERT_TRUE(cmd.twist(std::nan(""), 0.0));
  ASSERT_TRUE(cmd.twist(0.1, 0.0, std::numeric_limits<double>::infinity()));  // inf in linear.y
  ASSERT_TRUE(cmd.twist(100.0, 0.0));  // beyond the REST decoder's 5 m/s
  ASSERT_TRUE(cmd.twist(0.0, -50.0));  // beyond 10 rad/s
  ASSERT_TRUE(wait_until([&] { return rig.bridge->counters().cmd_vel_received >= 4; }, 5000ms));
  const auto c = rig.bridge->counters();
  EXPECT_EQ(c.cmd_vel_rejected_non_finite, 2u);
  EXPECT_EQ(c.cmd_vel_rejected_out_of_range, 2u);
  EXPECT_EQ(c.cmd_vel_accepted, 0u);
  EXPECT_EQ(rig.arbiter.counters().rejected_non_finite, 2u);  // the arbiter's own count, as REST/WS
  EXPECT_EQ(rig.arbiter.counters().teleop_messages, 0u);
  EXPECT_TRUE(rig.teleop_decisions().empty());
}

TEST_F(BridgeTest, CmdVelFloodIsRateLimitedAndCounted) {
  Rig rig("flood");
  Pub cmd(test_domain(), rig.name, Topic::kCmdVel);
  ASSERT_TRUE(cmd.wait_matched());
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 400; ++i) cmd.twist(0.2, 0.0);
  // Best effort: some of the flood may be lost on the way; wait until the count settles.
  std::uint64_t last = 0;
  wait_until([&] {
    const std::uint64_t now = rig.bridge->counters().cmd_vel_received;
    const bool settled = now == last && now > 0;
    last = now;
    std::this_thread::sleep_for(100ms);
    return settled;
  }, 5000ms);
  const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const auto c = rig.bridge->counters();
  EXPECT_GT(c.cmd_vel_received, 100u);
  EXPECT_GT(c.cmd_vel_rejected_rate, 0u);
  EXPECT_EQ(c.cmd_vel_accepted + c.cmd_vel_rejected_rate, c.cmd_vel_received);
  // Token bucket: burst 20 + 100 per second.
  EXPECT_LE(static_cast<double>(c.cmd_vel_accepted), 20.0 + 100.0 * elapsed_s + 1.0);
  EXPECT_EQ(rig.arbiter.counters().teleop_messages, c.cmd_vel_accepted);
}

TEST_F(BridgeTest, GoalPoseInTheWrongFrameOrInvalidIsRejectedAndTheRightOneAccepted) {
  Rig rig("goal");
  Pub goal(test_domain(), rig.name, Topic::kGoalPose);
  ASSERT_TRUE(goal.wait_matched());
  ASSERT_TRUE(goal.pose("odom", 1.0, 2.0, 0.5));
  ASSERT_TRUE(goal.pose("map", 1.0, 2.0, 0.5, 0.5));  // |q| = 0.5
  ASSERT_TRUE(goal.pose("map", 2e4, 0.0, 0.0));       // beyond 1e4 m
  ASSERT_TRUE(goal.pose("map", 1.0, 2.0, 0.5));
  ASSERT_TRUE(wait_until([&] { return rig.bridge->counters().goal_pose_received >= 4; }, 5000ms));
  const auto c = rig.bridge->counters();
  EXPECT_EQ(c.goal_pose_rejected_frame, 1u);
  EXPECT_EQ(c.goal_pose_rejected_invalid, 2u);
  EXPECT_EQ(c.goal_pose_accepted, 1u);
  ASSERT_EQ(rig.goal_count(), 1u);
  std::lock_guard lock(rig.mutex);
  EXPECT_DOUBLE_EQ(rig.goals[0].x, 1.0);
  EXPECT_DOUBLE_EQ(rig.goals[0].y, 2.0);
  EXPECT_NEAR(rig.goals[0].yaw, 0.5, 1e-12);
}

TEST_F(BridgeTest, LateJoinerGetsTheCurrentStateAtOnce) {
  Rig rig("late");
  for (int i = 0; i < 3; ++i) {
    rig.bus.publish_state(sample_state(i));
    ASSERT_TRUE(wait_until([&] { return rig.bridge->counters().state_published >= static_cast<std::uint64_t>(i + 1); },
                           2000ms));
  }
  // Joins after the last publication; nothing more is published.
  Sub state(test_domain(), rig.name, Topic::kState);
  const auto got = state.wait_for(3, 5000ms);
  ASSERT_FALSE(got.empty());
  EXPECT_EQ(got.back()["seq"], 3);
  EXPECT_DOUBLE_EQ(got.back()["x"].get<double>(), 2.0);
  // A volatile topic (pose) gives a late joiner nothing.
  Sub pose(test_domain(), rig.name, Topic::kPose);
  ASSERT_TRUE(pose.wait_matched());
  std::this_thread::sleep_for(300ms);
  EXPECT_TRUE(pose.take().empty());
}

TEST_F(BridgeTest, EveryStateVersionIsPublishedOrCountedEvenInABurst) {
  Rig rig("burst");
  // 50 versions in a tight loop (microseconds): fewer than the bridge queues (64), so every one
  // is published however late its thread runs.
  for (int i = 0; i < 50; ++i) rig.bus.publish_state(sample_state(i));
  ASSERT_TRUE(wait_until([&] { return rig.bridge->counters().state_published >= 50; }, 10000ms));
  auto c = rig.bridge->counters();
  EXPECT_EQ(c.state_published, 50u);
  EXPECT_EQ(c.pose_published, 50u);
  EXPECT_EQ(c.state_versions_skipped, 0u);
  // 500 more: some may be dropped from the bounded queue when the thread lags, but every version is
  // either published or counted as skipped.
  for (int i = 0; i < 500; ++i) rig.bus.publish_state(sample_state(i));
  ASSERT_TRUE(wait_until([&] {
    const auto k = rig.bridge->counters();
    return k.state_published + k.state_versions_skipped >= 550;
  }, 10000ms));
  c = rig.bridge->counters();
  EXPECT_EQ(c.state_published + c.state_versions_skipped, 550u);
  EXPECT_GE(c.state_published, 50u + 64u);  // at least a full queue of the second burst
  EXPECT_EQ(c.write_errors, 0u);
}

TEST_F(BridgeTest, BadCycloneConfigurationIsADdsError) {
  server::StateBus bus;
  server::CommandArbiter arbiter({}, [](const server::ArbiterDecision&) {}, steady_now);
  BridgeOptions o;
  o.domain_id = test_domain(1);  // a domain this process has not configured yet
  o.robot_name = unique_name("bad");
  o.cyclone_config = "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"no_such_if0\"/>"
                     "</Interfaces></General></Domain></CycloneDDS>";
  EXPECT_THROW(Bridge(o, bus, arbiter, nullptr), DdsError);
  o.cyclone_config = "<CycloneDDS><Domain><Nonsense>1</Nonsense></Domain></CycloneDDS>";
  EXPECT_THROW(Bridge(o, bus, arbiter, nullptr), DdsError);
  o.cyclone_config = "file:///nonexistent/cyclone.xml";
  EXPECT_THROW(Bridge(o, bus, arbiter, nullptr), DdsError);
  // The slot robotd uses reports instead of throwing.
  server::dds::BridgeSlot slot;
  const std::string why = slot.start(o, bus, arbiter, nullptr);
  EXPECT_NE(why, "");
  EXPECT_FALSE(slot.running());
  EXPECT_EQ(slot.metrics_text(), "");
  o.cyclone_config.clear();
  o.domain_id = 300;
  EXPECT_THROW(Bridge(o, bus, arbiter, nullptr), DdsError);
}

TEST(DdsNames, RobotNamesFollowRos2Rules) {
  EXPECT_NO_THROW(server::dds::validate_robot_name("robot"));
  EXPECT_NO_THROW(server::dds::validate_robot_name("fleet_a/robot_1"));
  EXPECT_THROW(server::dds::validate_robot_name(""), std::invalid_argument);
  EXPECT_THROW(server::dds::validate_robot_name("1robot"), std::invalid_argument);
  EXPECT_THROW(server::dds::validate_robot_name("robot-1"), std::invalid_argument);
  EXPECT_THROW(server::dds::validate_robot_name("/robot"), std::invalid_argument);
  EXPECT_THROW(server::dds::validate_robot_name("a//b"), std::invalid_argument);
  EXPECT_EQ(server::dds::ros_topic_name("robot1", "pose"), "rt/robot1/pose");
}

TEST(DdsConversions, RosTimeRoundTripsAndNumbersMatchTheirStandards) {
  const std::int64_t t = 1'765'000'000'123'456'789;
  const auto rt = detail::to_ros_time(t);
  EXPECT_EQ(rt.sec, 1'765'000'000);
  EXPECT_EQ(rt.nanosec, 123'456'789u);
  EXPECT_EQ(detail::from_ros_time(rt), t);
  EXPECT_EQ(detail::to_ros_time(-5).sec, 0);
  EXPECT_EQ(detail::goal_status_number(api::GoalStatus::kSucceeded), 4);  // action_msgs/GoalStatus
  EXPECT_EQ(detail::goal_status_number(api::GoalStatus::kCanceled), 5);
  EXPECT_EQ(detail::goal_status_number(api::GoalStatus::kAborted), 6);
  EXPECT_NEAR(detail::yaw_of(0, 0, std::sin(-1.0), std::cos(-1.0)), -2.0, 1e-12);
  // The generated type names are ROS 2's.
  EXPECT_STREQ(detail::topic_info(detail::Topic::kCmdVel).descriptor->m_typename, "geometry_msgs::msg::dds_::Twist_");
  EXPECT_STREQ(detail::topic_info(detail::Topic::kSlip).descriptor->m_typename, "robotd_msgs::msg::dds_::SlipStatus_");
}

}  // namespace
