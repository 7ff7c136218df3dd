#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "api/messages_json.hpp"

namespace {

using nlohmann::json;

api::RobotState full_state() {
  api::RobotState s;
  s.stamp = api::Time::from_ns(12'345'678'901);
  s.pose = {1.5, -2.25, 0.1, 0.7, 0.0, 0.0, std::sin(0.35), std::cos(0.35)};
  s.velocity = {0.4, -0.2};
  s.tracking = api::TrackingState::kRelocalized;
  s.slip = {0.83, true};
  s.estop = true;
  s.command_source = api::CommandSource::kEstop;
  s.drives = {{"left", "operation_enabled", ""}, {"right", "fault", "0x7500 communication"}};
  s.goal = api::GoalProgress{"g-7", api::GoalStatus::kActive, 3.5, std::numeric_limits<double>::quiet_NaN()};
  s.mode = api::RobotMode::kEmergency;
  s.battery = 0.62;
  s.map_name = "in_ge_quad";
  s.ground_truth = api::Pose{1.4, -2.2, 0.0, 0.69, 0.0, 0.0, std::sin(0.345), std::cos(0.345)};
  return s;
}

std::set<std::string> keys(const json& j) {
  std::set<std::string> out;
  for (const auto& [k, v] : j.items()) out.insert(k);
  return out;
}

// Expects decode(text) to throw api::JsonError whose message contains `fragment`.
template <typename F>
void expect_rejected(F decode, const std::string& text, const std::string& fragment) {
  try {
    decode(json::parse(text));
    ADD_FAILURE() << "accepted: " << text;
  } catch (const api::JsonError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
        << "message \"" << e.what() << "\" lacks \"" << fragment << "\" for " << text;
  }
}

TEST(RobotStateJsonTest, HasExactlyTheContractKeys) {
  const json j = api::to_json(full_state());
  EXPECT_EQ(keys(j), (std::set<std::string>{"stamp", "pose", "velocity", "tracking", "slip", "estop",
                                            "command_source", "drives", "goal", "mode", "battery",
                                            "map_name", "ground_truth"}));
  const std::set<std::string> pose_keys{"x", "y", "z", "yaw", "qx", "qy", "qz", "qw"};
  EXPECT_EQ(keys(j["pose"]), pose_keys);
  EXPECT_EQ(keys(j["ground_truth"]), pose_keys);
  EXPECT_EQ(keys(j["velocity"]), (std::set<std::string>{"linear_mps", "angular_radps"}));
  EXPECT_EQ(keys(j["slip"]), (std::set<std::string>{"factor", "slipping"}));
  EXPECT_EQ(keys(j["goal"]), (std::set<std::string>{"id", "status", "distance_remaining_m", "eta_s"}));
  EXPECT_EQ(keys(j["drives"][0]), (std::set<std::string>{"name", "state", "fault"}));
  EXPECT_EQ(j["tracking"], "relocalized");
  EXPECT_EQ(j["estop"], true);
  EXPECT_EQ(j["mode"], 5);
  EXPECT_EQ(j["command_source"], "estop");
  EXPECT_EQ(j["goal"]["status"], "active");
  EXPECT_TRUE(j["goal"]["eta_s"].is_null());
  EXPECT_DOUBLE_EQ(j["stamp"].get<double>(), 12.345678901);
}

TEST(RobotStateJsonTest, OutsideSimulationHasNoGroundTruthAndNullsForUnknowns) {
  api::RobotState s;  // defaults: no goal, battery unknown, no ground truth
  const json j = api::to_json(s);
  EXPECT_FALSE(j.contains("ground_truth"));
  EXPECT_TRUE(j["goal"].is_null());
  EXPECT_TRUE(j["battery"].is_null());
  EXPECT_EQ(j["tracking"], "initializing");
  EXPECT_EQ(j["mode"], 0);
  EXPECT_EQ(j["pose"]["qw"], 1.0);
  const api::RobotState back = api::robot_state_from_json(json::parse(j.dump()));
  EXPECT_FALSE(back.ground_truth.has_value());
  EXPECT_FALSE(back.goal.has_value());
  EXPECT_TRUE(std::isnan(back.battery));
}

TEST(RobotStateJsonTest, RoundTripsEveryField) {
  const api::RobotState s = full_state();
  const api::RobotState b = api::robot_state_from_json(json::parse(api::to_json(s).dump()));
  EXPECT_EQ(b.stamp, s.stamp);
  EXPECT_DOUBLE_EQ(b.pose.x, s.pose.x);
  EXPECT_DOUBLE_EQ(b.pose.y, s.pose.y);
  EXPECT_DOUBLE_EQ(b.pose.yaw, s.pose.yaw);
  EXPECT_DOUBLE_EQ(b.pose.qz, s.pose.qz);
  EXPECT_DOUBLE_EQ(b.pose.qw, s.pose.qw);
  EXPECT_DOUBLE_EQ(b.velocity.linear_mps, 0.4);
  EXPECT_DOUBLE_EQ(b.velocity.angular_radps, -0.2);
  EXPECT_EQ(b.tracking, api::TrackingState::kRelocalized);
  EXPECT_DOUBLE_EQ(b.slip.factor, 0.83);
  EXPECT_TRUE(b.slip.slipping);
  EXPECT_TRUE(b.estop);
  EXPECT_EQ(b.command_source, api::CommandSource::kEstop);
  ASSERT_EQ(b.drives.size(), 2u);
  EXPECT_EQ(b.drives[1].name, "right");
  EXPECT_EQ(b.drives[1].state, "fault");
  EXPECT_EQ(b.drives[1].fault, "0x7500 communication");
  ASSERT_TRUE(b.goal.has_value());
  EXPECT_EQ(b.goal->id, "g-7");
  EXPECT_EQ(b.goal->status, api::GoalStatus::kActive);
  EXPECT_DOUBLE_EQ(b.goal->distance_remaining_m, 3.5);
  EXPECT_TRUE(std::isnan(b.goal->eta_s));
  EXPECT_EQ(b.mode, api::RobotMode::kEmergency);
  EXPECT_DOUBLE_EQ(b.battery, 0.62);
  EXPECT_EQ(b.map_name, "in_ge_quad");
  ASSERT_TRUE(b.ground_truth.has_value());
  EXPECT_DOUBLE_EQ(b.ground_truth->x, 1.4);
}

TEST(RobotStateJsonTest, DecoderRejectsUnknownAndMissingKeys) {
  json j = api::to_json(full_state());
  j["pose"]["w"] = 1.0;
  expect_rejected(api::robot_state_from_json, j.dump(), "state.pose.w: unknown key");
  j = api::to_json(full_state());
  j.erase("estop");
  expect_rejected(api::robot_state_from_json, j.dump(), "state.estop: missing");
  j = api::to_json(full_state());
  j["tracking"] = "confused";
  expect_rejected(api::robot_state_from_json, j.dump(), "state.tracking: unknown value");
  j = api::to_json(full_state());
  j["mode"] = 9;
  expect_rejected(api::robot_state_from_json, j.dump(), "state.mode: out of range");
  j = api::to_json(full_state());
  j["drives"][1]["fault"] = 3;
  expect_rejected(api::robot_state_from_json, j.dump(), "state.drives[1].fault: expected a string");
}

TEST(TeleopJsonTest, RoundTrips) {
  const api::TeleopCommand c{-1.25, 2.5};
  const api::TeleopCommand b = api::teleop_from_json(json::parse(api::to_json(c).dump()));
  EXPECT_DOUBLE_EQ(b.linear_mps, -1.25);
  EXPECT_DOUBLE_EQ(b.angular_radps, 2.5);
}

TEST(TeleopJsonTest, AcceptsTheRangeLimitsExactly) {
  const auto c = api::teleop_from_json(json::parse(R"({"linear_mps": -5, "angular_radps": 10})"));
  EXPECT_DOUBLE_EQ(c.linear_mps, -5.0);
  EXPECT_DOUBLE_EQ(c.angular_radps, 10.0);
}

TEST(TeleopJsonTest, RejectsBadBodies) {
  const auto decode = api::teleop_from_json;
  expect_rejected(decode, R"([1, 2])", "teleop: expected an object");
  expect_rejected(decode, R"({"linear_mps": 0.1})", "teleop.angular_radps: missing");
  expect_rejected(decode, R"({"linear_mps": "fast", "angular_radps": 0})", "teleop.linear_mps: expected a number");
  expect_rejected(decode, R"({"linear_mps": true, "angular_radps": 0})", "teleop.linear_mps: expected a number");
  expect_rejected(decode, R"({"linear_mps": null, "angular_radps": 0})", "teleop.linear_mps: expected a number");
  expect_rejected(decode, R"({"linear_mps": 5.01, "angular_radps": 0})", "teleop.linear_mps: out of range");
  expect_rejected(decode, R"({"linear_mps": 0, "angular_radps": -10.5})", "teleop.angular_radps: out of range");
  expect_rejected(decode, R"({"linear_mps": 0, "angular_radps": 0, "boost": 1})", "teleop.boost: unknown key");
}

TEST(TeleopJsonTest, RejectsNonFiniteNumbersBuiltInMemory) {
  // JSON text cannot carry NaN, but a json value built in memory (e.g. by a DDS bridge) can.
  json j = {{"linear_mps", std::numeric_limits<double>::quiet_NaN()}, {"angular_radps", 0.0}};
  EXPECT_THROW(api::teleop_from_json(j), api::JsonError);
  j = {{"linear_mps", 0.0}, {"angular_radps", std::numeric_limits<double>::infinity()}};
  try {
    api::teleop_from_json(j);
    ADD_FAILURE() << "accepted inf";
  } catch (const api::JsonError& e) {
    EXPECT_NE(std::string(e.what()).find("teleop.angular_radps: not a finite number"), std::string::npos) << e.what();
  }
}

TEST(GoalRequestJsonTest, RoundTripsAndRejects) {
  const api::GoalRequest g{12.5, -3.0, 1.57};
  const api::GoalRequest b = api::goal_request_from_json(json::parse(api::to_json(g).dump()));
  EXPECT_DOUBLE_EQ(b.x, 12.5);
  EXPECT_DOUBLE_EQ(b.y, -3.0);
  EXPECT_DOUBLE_EQ(b.yaw, 1.57);
  const auto decode = api::goal_request_from_json;
  expect_rejected(decode, R"({"x": 1, "y": 2})", "goal.yaw: missing");
  expect_rejected(decode, R"({"x": 10001, "y": 2, "yaw": 0})", "goal.x: out of range");
  expect_rejected(decode, R"({"x": 1, "y": -1e5, "yaw": 0})", "goal.y: out of range");
  expect_rejected(decode, R"({"x": 1, "y": 2, "yaw": 90})", "goal.yaw: out of range");
  expect_rejected(decode, R"({"x": "1", "y": 2, "yaw": 0})", "goal.x: expected a number");
  expect_rejected(decode, R"({"x": 1, "y": 2, "yaw": 0, "id": "mine"})", "goal.id: unknown key");
  expect_rejected(decode, R"("x=1")", "goal: expected an object");
}

TEST(GoalJsonTest, RoundTrips) {
  api::Goal g;
  g.id = "g-1";
  g.x = 1.0;
  g.y = 2.0;
  g.yaw = -0.5;
  g.status = api::GoalStatus::kAborted;
  g.reason = "path blocked";
  g.accepted_at = api::Time::from_ns(1'000'000'000);
  g.updated_at = api::Time::from_ns(4'500'000'000);
  const json j = api::to_json(g);
  EXPECT_EQ(j["status"], "aborted");
  const api::Goal b = api::goal_from_json(json::parse(j.dump()));
  EXPECT_EQ(b.id, "g-1");
  EXPECT_DOUBLE_EQ(b.yaw, -0.5);
  EXPECT_EQ(b.status, api::GoalStatus::kAborted);
  EXPECT_EQ(b.reason, "path blocked");
  EXPECT_EQ(b.accepted_at, g.accepted_at);
  EXPECT_EQ(b.updated_at, g.updated_at);
}

TEST(GoalJsonTest, EveryStatusNameRoundTrips) {
  for (auto s : {api::GoalStatus::kAccepted, api::GoalStatus::kActive, api::GoalStatus::kSucceeded,
                 api::GoalStatus::kAborted, api::GoalStatus::kCanceled}) {
    EXPECT_EQ(api::goal_status_from_string(api::to_string(s)), s);
  }
  EXPECT_EQ(api::to_string(api::GoalStatus::kCanceled), "canceled");
  EXPECT_FALSE(api::goal_status_from_string("cancelled").has_value());
}

TEST(SeriesJsonTest, TrajectoryAndSlipPointsRoundTrip) {
  const api::TrajectoryPoint p{42, api::Time::from_ns(3'000'000'001), 1.0, 2.0, 0.5, -3.0};
  const json jp = api::to_json(p);
  EXPECT_EQ(keys(jp), (std::set<std::string>{"seq", "t", "x", "y", "z", "yaw"}));
  const auto bp = api::trajectory_point_from_json(json::parse(jp.dump()));
  EXPECT_EQ(bp.seq, 42u);
  EXPECT_EQ(bp.t, p.t);
  EXPECT_DOUBLE_EQ(bp.z, 0.5);
  EXPECT_DOUBLE_EQ(bp.yaw, -3.0);

  const api::SlipPoint s{7, api::Time::from_ns(2'500'000'000), 0.4, true};
  const json js = api::to_json(s);
  EXPECT_EQ(keys(js), (std::set<std::string>{"seq", "t", "factor", "slipping", "yaw_rate_diff_radps"}));
  EXPECT_TRUE(js["yaw_rate_diff_radps"].is_null());  // NaN: the pipeline does not compare them
  const auto bs = api::slip_point_from_json(json::parse(js.dump()));
  EXPECT_EQ(bs.seq, 7u);
  EXPECT_EQ(bs.t, s.t);
  EXPECT_DOUBLE_EQ(bs.factor, 0.4);
  EXPECT_TRUE(bs.slipping);
  EXPECT_TRUE(std::isnan(bs.yaw_rate_diff_radps));
  api::SlipPoint d = s;
  d.yaw_rate_diff_radps = -0.25;
  EXPECT_DOUBLE_EQ(api::slip_point_from_json(json::parse(api::to_json(d).dump())).yaw_rate_diff_radps, -0.25);

  expect_rejected(api::trajectory_point_from_json, R"({"seq": -1, "t": 0, "x": 0, "y": 0, "z": 0, "yaw": 0})",
                  "trajectory_point.seq: expected an integer >= 0");
  expect_rejected(api::slip_point_from_json, R"({"seq": 1, "t": 0, "factor": 0, "slipping": 1})",
                  "slip_point.slipping: expected true or false");
}

TEST(ApiErrorJsonTest, BodyShapeCodesAndStatuses) {
  const api::ApiError e{api::ErrorCode::kPayloadTooLarge, "body over 4096 bytes"};
  const json j = api::to_json(e);
  EXPECT_EQ(j, json::parse(R"({"error": {"code": "payload_too_large", "message": "body over 4096 bytes"}})"));
  const api::ApiError b = api::api_error_from_json(json::parse(j.dump()));
  EXPECT_EQ(b.code, api::ErrorCode::kPayloadTooLarge);
  EXPECT_EQ(b.message, e.message);

  EXPECT_EQ(api::http_status(api::ErrorCode::kBadRequest), 400);
  EXPECT_EQ(api::http_status(api::ErrorCode::kUnauthorized), 401);
  EXPECT_EQ(api::http_status(api::ErrorCode::kNotFound), 404);
  EXPECT_EQ(api::http_status(api::ErrorCode::kMethodNotAllowed), 405);
  EXPECT_EQ(api::http_status(api::ErrorCode::kConflict), 409);
  EXPECT_EQ(api::http_status(api::ErrorCode::kPayloadTooLarge), 413);
  EXPECT_EQ(api::http_status(api::ErrorCode::kTooManyRequests), 429);
  EXPECT_EQ(api::http_status(api::ErrorCode::kInternal), 500);
  expect_rejected(api::api_error_from_json, R"({"error": {"code": "teapot", "message": ""}})",
                  "body.error.code: unknown value");
}

}  // namespace
