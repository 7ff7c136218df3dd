#pragma once
/// @file
/// JSON codecs of the daemon's contract (api/messages.hpp); shapes in docs/api.md.
/// Encoders write every field (NaN -> null where the field is nullable). Decoders are strict:
/// unknown keys, wrong types, missing required fields, non-finite or out-of-range numbers throw
/// api::JsonError naming the key path. Times are seconds as JSON numbers (a double: exact to the
/// nanosecond for sim-time stamps, to ~0.25 us for Unix-epoch stamps).

#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "api/json.hpp"
#include "api/messages.hpp"

namespace api {

// Enum names as they appear in JSON.
std::string_view to_string(TrackingState s);
std::string_view to_string(GoalStatus s);
std::string_view to_string(CommandSource s);
std::string_view to_string(ErrorCode c);
/// nullopt for an unknown name.
std::optional<TrackingState> tracking_state_from_string(std::string_view s);
std::optional<GoalStatus> goal_status_from_string(std::string_view s);
std::optional<CommandSource> command_source_from_string(std::string_view s);
std::optional<ErrorCode> error_code_from_string(std::string_view s);
/// The HTTP status of an error code (400, 401, 404, 405, 409, 413, 429, 500).
int http_status(ErrorCode c);

nlohmann::json to_json(const Pose& p);
nlohmann::json to_json(const RobotState& s);
nlohmann::json to_json(const TeleopCommand& c);
nlohmann::json to_json(const GoalRequest& g);
nlohmann::json to_json(const Goal& g);
nlohmann::json to_json(const TrajectoryPoint& p);
nlohmann::json to_json(const SlipPoint& p);
/// {"seq","kind","t","match_t","inliers","cue","shift_m","yaw_change_rad","trajectory_revision"}
nlohmann::json to_json(const LoopEvent& e);
/// {"path","keyframes","bytes","milliseconds"}
nlohmann::json to_json(const MapSaved& m);
nlohmann::json to_json(const ApiError& e);

/// Requests: every field required, ranges as documented on the structs.
TeleopCommand teleop_from_json(const nlohmann::json& j);
GoalRequest goal_request_from_json(const nlohmann::json& j);

/// Server messages, for clients and tests: all keys required except the optional ones
/// (ground_truth; goal/battery may be null).
Pose pose_from_json(const nlohmann::json& j, const std::string& path = "pose");
RobotState robot_state_from_json(const nlohmann::json& j);
Goal goal_from_json(const nlohmann::json& j);
TrajectoryPoint trajectory_point_from_json(const nlohmann::json& j);
SlipPoint slip_point_from_json(const nlohmann::json& j);
ApiError api_error_from_json(const nlohmann::json& j);

}  // namespace api
