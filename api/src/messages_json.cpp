#include "api/messages_json.hpp"

#include <array>
#include <cmath>
#include <nlohmann/json.hpp>
#include <utility>

#include "object_reader.hpp"

namespace api {
namespace {

using detail::ObjectReader;
using nlohmann::json;

template <typename E, std::size_t N>
std::optional<E> lookup(const std::array<std::pair<E, std::string_view>, N>& names, std::string_view s) {
  for (const auto& [e, name] : names) {
    if (name == s) return e;
  }
  return std::nullopt;
}

template <typename E, std::size_t N>
std::string_view name_of(const std::array<std::pair<E, std::string_view>, N>& names, E e) {
  for (const auto& [v, name] : names) {
    if (v == e) return name;
  }
  return "unknown";
}

constexpr std::array<std::pair<TrackingState, std::string_view>, 4> kTrackingNames{{
    {TrackingState::kInitializing, "initializing"},
    {TrackingState::kTracking, "tracking"},
    {TrackingState::kLost, "lost"},
    {TrackingState::kRelocalized, "relocalized"},
}};
constexpr std::array<std::pair<GoalStatus, std::string_view>, 5> kGoalStatusNames{{
    {GoalStatus::kAccepted, "accepted"},
    {GoalStatus::kActive, "active"},
    {GoalStatus::kSucceeded, "succeeded"},
    {GoalStatus::kAborted, "aborted"},
    {GoalStatus::kCanceled, "canceled"},
}};
constexpr std::array<std::pair<CommandSource, std::string_view>, 4> kSourceNames{{
    {CommandSource::kNone, "none"},
    {CommandSource::kGoal, "goal"},
    {CommandSource::kTeleop, "teleop"},
    {CommandSource::kEstop, "estop"},
}};
constexpr std::array<std::pair<ErrorCode, std::string_view>, 8> kErrorNames{{
    {ErrorCode::kBadRequest, "bad_request"},
    {ErrorCode::kUnauthorized, "unauthorized"},
    {ErrorCode::kNotFound, "not_found"},
    {ErrorCode::kMethodNotAllowed, "method_not_allowed"},
    {ErrorCode::kConflict, "conflict"},
    {ErrorCode::kPayloadTooLarge, "payload_too_large"},
    {ErrorCode::kTooManyRequests, "too_many_requests"},
    {ErrorCode::kInternal, "internal"},
}};

json nullable(double d) { return std::isfinite(d) ? json(d) : json(nullptr); }

// Reads an enum given by its name.
template <typename E>
E enum_value(ObjectReader& r, const std::string& key, std::optional<E> (*parse)(std::string_view)) {
  r.require(key);
  const std::string s = r.string(key, "");
  const auto e = parse(s);
  if (!e) throw JsonError(r.where(key) + ": unknown value \"" + s + "\"");
  return *e;
}

Time time_value(ObjectReader& r, const std::string& key) {
  return Time::from_seconds(r.required_number(key));
}

const json& required_value(ObjectReader& r, const std::string& key) {
  r.require(key);
  return *r.value(key);
}

}  // namespace

std::string_view to_string(TrackingState s) { return name_of(kTrackingNames, s); }
std::string_view to_string(GoalStatus s) { return name_of(kGoalStatusNames, s); }
std::string_view to_string(CommandSource s) { return name_of(kSourceNames, s); }
std::string_view to_string(ErrorCode c) { return name_of(kErrorNames, c); }
std::optional<TrackingState> tracking_state_from_string(std::string_view s) { return lookup(kTrackingNames, s); }
std::optional<GoalStatus> goal_status_from_string(std::string_view s) { return lookup(kGoalStatusNames, s); }
std::optional<CommandSource> command_source_from_string(std::string_view s) { return lookup(kSourceNames, s); }
std::optional<ErrorCode> error_code_from_string(std::string_view s) { return lookup(kErrorNames, s); }

int http_status(ErrorCode c) {
  switch (c) {
    case ErrorCode::kBadRequest: return 400;
    case ErrorCode::kUnauthorized: return 401;
    case ErrorCode::kNotFound: return 404;
    case ErrorCode::kMethodNotAllowed: return 405;
    case ErrorCode::kConflict: return 409;
    case ErrorCode::kPayloadTooLarge: return 413;
    case ErrorCode::kTooManyRequests: return 429;
    case ErrorCode::kInternal: return 500;
  }
  return 500;
}

// ---- encoders ----

json to_json(const Pose& p) {
  return {{"x", p.x}, {"y", p.y}, {"z", p.z}, {"yaw", p.yaw},
          {"qx", p.qx}, {"qy", p.qy}, {"qz", p.qz}, {"qw", p.qw}};
}

json to_json(const RobotState& s) {
  json drives = json::array();
  for (const auto& d : s.drives) drives.push_back({{"name", d.name}, {"state", d.state}, {"fault", d.fault}});
  json goal = nullptr;
  if (s.goal) {
    goal = {{"id", s.goal->id},
            {"status", to_string(s.goal->status)},
            {"distance_remaining_m", nullable(s.goal->distance_remaining_m)},
            {"eta_s", nullable(s.goal->eta_s)}};
  }
  json j = {{"stamp", s.stamp.seconds()},
            {"pose", to_json(s.pose)},
            {"velocity", {{"linear_mps", s.velocity.linear_mps}, {"angular_radps", s.velocity.angular_radps}}},
            {"tracking", to_string(s.tracking)},
            {"slip", {{"factor", s.slip.factor}, {"slipping", s.slip.slipping}}},
            {"estop", s.estop},
            {"command_source", to_string(s.command_source)},
            {"drives", drives},
            {"goal", goal},
            {"mode", static_cast<int>(s.mode)},
            {"battery", nullable(s.battery)},
            {"map_name", s.map_name}};
  if (s.ground_truth) j["ground_truth"] = to_json(*s.ground_truth);
  return j;
}

json to_json(const TeleopCommand& c) {
  return {{"linear_mps", c.linear_mps}, {"angular_radps", c.angular_radps}};
}

json to_json(const GoalRequest& g) { return {{"x", g.x}, {"y", g.y}, {"yaw", g.yaw}}; }

json to_json(const Goal& g) {
  return {{"id", g.id},
          {"x", g.x},
          {"y", g.y},
          {"yaw", g.yaw},
          {"status", to_string(g.status)},
          {"reason", g.reason},
          {"accepted_at", g.accepted_at.seconds()},
          {"updated_at", g.updated_at.seconds()},
          {"distance_remaining_m", nullable(g.distance_remaining_m)},
          {"eta_s", nullable(g.eta_s)}};
}

json to_json(const TrajectoryPoint& p) {
  return {{"seq", p.seq}, {"t", p.t.seconds()}, {"x", p.x}, {"y", p.y}, {"z", p.z}, {"yaw", p.yaw}};
}

json to_json(const SlipPoint& p) {
  return {{"seq", p.seq},
          {"t", p.t.seconds()},
          {"factor", p.factor},
          {"slipping", p.slipping},
          {"yaw_rate_diff_radps", nullable(p.yaw_rate_diff_radps)}};
}

const char* to_string(LoopEvent::Kind kind) {
  switch (kind) {
    case LoopEvent::Kind::kLoop: return "loop";
    case LoopEvent::Kind::kRelocalization: return "relocalization";
    case LoopEvent::Kind::kMapLocalized: return "map_localized";
  }
  return "unknown";
}

const char* to_string(LoopEvent::Cue cue) {
  switch (cue) {
    case LoopEvent::Cue::kOrb: return "orb";
    case LoopEvent::Cue::kDepth: return "depth";
    case LoopEvent::Cue::kFloor: return "floor";
  }
  return "unknown";
}

json to_json(const LoopEvent& e) {
  return {{"seq", e.seq},
          {"kind", to_string(e.kind)},
          {"t", e.t.seconds()},
          {"match_t", e.match_t.seconds()},
          {"inliers", e.inliers},
          {"cue", to_string(e.cue)},
          {"shift_m", e.shift_m},
          {"yaw_change_rad", e.yaw_change_rad},
          {"trajectory_revision", e.trajectory_revision}};
}

json to_json(const MapSaved& m) {
  return {{"path", m.path}, {"keyframes", m.keyframes}, {"bytes", m.bytes}, {"milliseconds", m.milliseconds}};
}

json to_json(const ApiError& e) {
  return {{"error", {{"code", to_string(e.code)}, {"message", e.message}}}};
}

// ---- decoders ----

TeleopCommand teleop_from_json(const json& j) {
  ObjectReader r(j, "teleop");
  TeleopCommand c;
  c.linear_mps = r.required_in_range("linear_mps", -kMaxTeleopLinearMps, kMaxTeleopLinearMps);
  c.angular_radps = r.required_in_range("angular_radps", -kMaxTeleopAngularRadps, kMaxTeleopAngularRadps);
  r.finish();
  return c;
}

GoalRequest goal_request_from_json(const json& j) {
  ObjectReader r(j, "goal");
  GoalRequest g;
  g.x = r.required_in_range("x", -kMaxGoalCoordinateM, kMaxGoalCoordinateM);
  g.y = r.required_in_range("y", -kMaxGoalCoordinateM, kMaxGoalCoordinateM);
  g.yaw = r.required_in_range("yaw", -kMaxGoalYawRad, kMaxGoalYawRad);
  r.finish();
  return g;
}

Pose pose_from_json(const json& j, const std::string& path) {
  ObjectReader r(j, path);
  Pose p;
  p.x = r.required_number("x");
  p.y = r.required_number("y");
  p.z = r.required_number("z");
  p.yaw = r.required_number("yaw");
  p.qx = r.required_number("qx");
  p.qy = r.required_number("qy");
  p.qz = r.required_number("qz");
  p.qw = r.required_number("qw");
  r.finish();
  return p;
}

RobotState robot_state_from_json(const json& j) {
  ObjectReader r(j, "state");
  RobotState s;
  s.stamp = time_value(r, "stamp");
  s.pose = pose_from_json(required_value(r, "pose"), "state.pose");
  {
    ObjectReader rv(required_value(r, "velocity"), "state.velocity");
    s.velocity.linear_mps = rv.required_number("linear_mps");
    s.velocity.angular_radps = rv.required_number("angular_radps");
    rv.finish();
  }
  s.tracking = enum_value<TrackingState>(r, "tracking", &tracking_state_from_string);
  {
    ObjectReader rs(required_value(r, "slip"), "state.slip");
    s.slip.factor = rs.required_number("factor");
    rs.require("slipping");
    s.slip.slipping = rs.boolean("slipping", false);
    rs.finish();
  }
  r.require("estop");
  s.estop = r.boolean("estop", false);
  s.command_source = enum_value<CommandSource>(r, "command_source", &command_source_from_string);
  {
    const json& drives = required_value(r, "drives");
    if (!drives.is_array()) throw JsonError("state.drives: expected an array");
    for (std::size_t i = 0; i < drives.size(); ++i) {
      ObjectReader rd(drives[i], "state.drives[" + std::to_string(i) + "]");
      DriveState d;
      rd.require("name");
      rd.require("state");
      rd.require("fault");
      d.name = rd.string("name", "");
      d.state = rd.string("state", "");
      d.fault = rd.string("fault", "");
      rd.finish();
      s.drives.push_back(std::move(d));
    }
  }
  {
    const json& goal = required_value(r, "goal");
    if (!goal.is_null()) {
      ObjectReader rg(goal, "state.goal");
      GoalProgress g;
      rg.require("id");
      g.id = rg.string("id", "");
      g.status = enum_value<GoalStatus>(rg, "status", &goal_status_from_string);
      rg.require("distance_remaining_m");
      rg.require("eta_s");
      g.distance_remaining_m = rg.nullable_number("distance_remaining_m", g.distance_remaining_m);
      g.eta_s = rg.nullable_number("eta_s", g.eta_s);
      rg.finish();
      s.goal = std::move(g);
    }
  }
  {
    r.require("mode");
    const int mode = r.integer("mode", 0);
    if (mode < 0 || mode > static_cast<int>(RobotMode::kAdapterError)) {
      throw JsonError("state.mode: out of range [0, 8]");
    }
    s.mode = static_cast<RobotMode>(mode);
  }
  r.require("battery");
  s.battery = r.nullable_number("battery", s.battery);
  r.require("map_name");
  s.map_name = r.string("map_name", "");
  if (const json* gt = r.value("ground_truth")) s.ground_truth = pose_from_json(*gt, "state.ground_truth");
  r.finish();
  return s;
}

Goal goal_from_json(const json& j) {
  ObjectReader r(j, "goal");
  Goal g;
  r.require("id");
  g.id = r.string("id", "");
  g.x = r.required_number("x");
  g.y = r.required_number("y");
  g.yaw = r.required_number("yaw");
  g.status = enum_value<GoalStatus>(r, "status", &goal_status_from_string);
  r.require("reason");
  g.reason = r.string("reason", "");
  g.accepted_at = time_value(r, "accepted_at");
  g.updated_at = time_value(r, "updated_at");
  g.distance_remaining_m = r.nullable_number("distance_remaining_m", g.distance_remaining_m);
  g.eta_s = r.nullable_number("eta_s", g.eta_s);
  r.finish();
  return g;
}

TrajectoryPoint trajectory_point_from_json(const json& j) {
  ObjectReader r(j, "trajectory_point");
  TrajectoryPoint p;
  r.require("seq");
  p.seq = r.unsigned_integer("seq", 0);
  p.t = time_value(r, "t");
  p.x = r.required_number("x");
  p.y = r.required_number("y");
  p.z = r.required_number("z");
  p.yaw = r.required_number("yaw");
  r.finish();
  return p;
}

SlipPoint slip_point_from_json(const json& j) {
  ObjectReader r(j, "slip_point");
  SlipPoint p;
  r.require("seq");
  p.seq = r.unsigned_integer("seq", 0);
  p.t = time_value(r, "t");
  p.factor = r.required_number("factor");
  r.require("slipping");
  p.slipping = r.boolean("slipping", false);
  p.yaw_rate_diff_radps = r.nullable_number("yaw_rate_diff_radps", p.yaw_rate_diff_radps);
  r.finish();
  return p;
}

ApiError api_error_from_json(const json& j) {
  ObjectReader outer(j, "body");
  ObjectReader r(required_value(outer, "error"), "body.error");
  ApiError e;
  const std::string code = (r.require("code"), r.string("code", ""));
  const auto c = error_code_from_string(code);
  if (!c) throw JsonError("body.error.code: unknown value \"" + code + "\"");
  e.code = *c;
  r.require("message");
  e.message = r.string("message", "");
  r.finish();
  outer.finish();
  return e;
}

}  // namespace api
