#pragma once
/// @file
/// The daemon's contract: the state it publishes and the commands it takes (REST, WebSocket, DDS
/// all carry these). Plain structs, no logic; JSON codecs live in api/messages_json.hpp and the
/// JSON shapes are documented in docs/api.md.

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "api/time.hpp"

namespace api {

/// State of the visual tracker, as the engine reports it.
enum class TrackingState : std::uint8_t {
  kInitializing,  ///< "initializing": not yet a map / first frames
  kTracking,      ///< "tracking"
  kLost,          ///< "lost": no pose from vision; the pose is dead reckoning
  kRelocalized,   ///< "relocalized": found the map again after being lost
};

/// Open-RMF RobotMode numbers (rmf_fleet_msgs/RobotMode), carried as the number in JSON.
enum class RobotMode : std::uint8_t {
  kIdle = 0,
  kCharging = 1,
  kMoving = 2,
  kPaused = 3,
  kWaiting = 4,
  kEmergency = 5,
  kGoingHome = 6,
  kDocking = 7,
  kAdapterError = 8,
};

/// Life of a navigation goal: accepted -> active -> succeeded | aborted | canceled.
enum class GoalStatus : std::uint8_t { kAccepted, kActive, kSucceeded, kAborted, kCanceled };

/// Which input produced the (v, omega) the wheels were given (CommandArbiter decision).
enum class CommandSource : std::uint8_t { kNone, kGoal, kTeleop, kEstop };

/// A pose in the map frame: T_world_body as position, yaw and the full quaternion.
struct Pose {
  double x = 0.0;    ///< m
  double y = 0.0;    ///< m
  double z = 0.0;    ///< m
  double yaw = 0.0;  ///< heading about world z (rad), in (-pi, pi]
  double qx = 0.0;
  double qy = 0.0;
  double qz = 0.0;
  double qw = 1.0;
};

/// Body velocity.
struct Velocity {
  double linear_mps = 0.0;     ///< forward speed (m/s)
  double angular_radps = 0.0;  ///< yaw rate (rad/s), counter-clockwise positive
};

/// Wheel slip as the engine estimates it.
struct SlipStatus {
  double factor = 0.0;    ///< slip factor phi_k (IMS-VSLAM paper, Eq. 9)
  bool slipping = false;  ///< the engine's slip flag
};

/// One wheel drive's state, as drive::WheelDriver reports it.
struct DriveState {
  std::string name;   ///< e.g. "left", "right"
  std::string state;  ///< CiA 402 state name, e.g. "operation_enabled", "fault"
  std::string fault;  ///< fault text; empty when none
};

/// Progress of the active goal, inside RobotState.
struct GoalProgress {
  std::string id;
  GoalStatus status = GoalStatus::kAccepted;
  double distance_remaining_m = std::numeric_limits<double>::quiet_NaN();  ///< NaN -> null
  double eta_s = std::numeric_limits<double>::quiet_NaN();                 ///< NaN -> null
};

/// Everything `GET /api/v1/state` returns; the latest one lives in server::StateBus.
struct RobotState {
  Time stamp;  ///< time of the pose estimate
  Pose pose;
  Velocity velocity;
  TrackingState tracking = TrackingState::kInitializing;
  SlipStatus slip;
  bool estop = false;                                  ///< e-stop latched
  CommandSource command_source = CommandSource::kNone; ///< who drives the wheels now
  std::vector<DriveState> drives;
  std::optional<GoalProgress> goal;  ///< the active goal; nullopt -> null
  RobotMode mode = RobotMode::kIdle;
  double battery = std::numeric_limits<double>::quiet_NaN();  ///< 0..1; NaN (unknown) -> null
  std::string map_name;
  std::optional<Pose> ground_truth;  ///< simulation only; the key is absent otherwise
};

/// Limits of the request decoders (larger values are rejected with api::JsonError, not clamped;
/// the CommandArbiter then clamps to the robot's configured, smaller limits).
inline constexpr double kMaxTeleopLinearMps = 5.0;
inline constexpr double kMaxTeleopAngularRadps = 10.0;
inline constexpr double kMaxGoalCoordinateM = 1e4;
inline constexpr double kMaxGoalYawRad = 6.283185307179586;  ///< |yaw| <= 2 pi

/// `POST /api/v1/teleop`: |linear_mps| <= 5, |angular_radps| <= 10, both required.
struct TeleopCommand {
  double linear_mps = 0.0;
  double angular_radps = 0.0;
};

/// `POST /api/v1/goals`: map frame, |x|, |y| <= 1e4 m, |yaw| <= 2 pi rad, all required.
struct GoalRequest {
  double x = 0.0;    ///< m
  double y = 0.0;    ///< m
  double yaw = 0.0;  ///< rad
};

/// A goal as the daemon tracks it (`GET /api/v1/goals/{id}`).
struct Goal {
  std::string id;
  double x = 0.0;    ///< m
  double y = 0.0;    ///< m
  double yaw = 0.0;  ///< rad
  GoalStatus status = GoalStatus::kAccepted;
  std::string reason;  ///< why it ended (aborted/canceled); empty otherwise
  Time accepted_at;
  Time updated_at;
  double distance_remaining_m = std::numeric_limits<double>::quiet_NaN();  ///< along the path; NaN -> null
  double eta_s = std::numeric_limits<double>::quiet_NaN();                 ///< NaN -> null
};

/// One point of a trajectory series (estimated or ground truth).
struct TrajectoryPoint {
  std::uint64_t seq = 0;  ///< 1, 2, 3, ... per series
  Time t;
  double x = 0.0;    ///< m
  double y = 0.0;    ///< m
  double z = 0.0;    ///< m
  double yaw = 0.0;  ///< rad
};

/// One point of the slip series.
struct SlipPoint {
  std::uint64_t seq = 0;  ///< 1, 2, 3, ...
  Time t;
  double factor = 0.0;
  bool slipping = false;
  /// Encoder minus gyro yaw rate (rad/s), what phi_k is computed from; NaN (-> null) when the
  /// pipeline does not compare them.
  double yaw_rate_diff_radps = std::numeric_limits<double>::quiet_NaN();
};

/// A loop-closure correction of the estimated trajectory (issue 9; WebSocket "loop" events):
/// a verified loop, a relocalization, or the first anchor in a loaded map. The estimated
/// trajectory series was re-expressed with it (TrajectoryPoint seqs kept, its revision bumped).
struct LoopEvent {
  enum class Kind : std::uint8_t { kLoop, kRelocalization, kMapLocalized };
  std::uint64_t seq = 0;  ///< 1, 2, 3, ...
  Kind kind = Kind::kLoop;
  Time t;        ///< stamp of the keyframe (or frame) that recognized the place
  Time match_t;  ///< stamp of the matched keyframe (a loaded map's: that run's clock)
  int inliers = 0;  ///< geometric verification inliers
  /// What recognized the place: ORB features (bag of words, PnP), the shape of the depth
  /// (point-to-plane ICP, docs/loop.md "Depth-geometry loops") or the floor's texture
  /// (docs/loop.md "Floor-texture loops"). JSON "cue": "orb" | "depth" | "floor".
  enum class Cue : std::uint8_t { kOrb, kDepth, kFloor };
  Cue cue = Cue::kOrb;
  /// How far the live pose moved with the correction (m) and its heading change (rad): the
  /// jump in the published pose stream.
  double shift_m = 0.0;
  double yaw_change_rad = 0.0;
  /// The estimated trajectory's revision after the correction (GET /trajectory "revision").
  std::uint64_t trajectory_revision = 0;
};
const char* to_string(LoopEvent::Kind kind);  ///< "loop", "relocalization", "map_localized"
const char* to_string(LoopEvent::Cue cue);    ///< "orb", "depth", "floor"

/// POST /slam/map/save's answer: the loop closure's map, written while the pipeline runs.
struct MapSaved {
  std::string path;              ///< the configured slam.save_map, as configured
  std::uint64_t keyframes = 0;   ///< keyframes in the file (a loaded map's included)
  std::uint64_t bytes = 0;       ///< file size
  double milliseconds = 0.0;     ///< snapshot and writing (wall, ms)
};

/// Stable error codes of the error body; each maps to one HTTP status (http_status()).
enum class ErrorCode : std::uint8_t {
  kBadRequest,        ///< 400 "bad_request": malformed JSON, wrong type, out of range, unknown key
  kUnauthorized,      ///< 401 "unauthorized": missing or wrong bearer token
  kNotFound,          ///< 404 "not_found": unknown route or goal id
  kMethodNotAllowed,  ///< 405 "method_not_allowed"
  kConflict,          ///< 409 "conflict": e.g. a goal while the e-stop is latched
  kPayloadTooLarge,   ///< 413 "payload_too_large"
  kTooManyRequests,   ///< 429 "too_many_requests": rate limit / WebSocket flood
  kInternal,          ///< 500 "internal"
};

/// The error body `{"error": {"code": "...", "message": "..."}}`.
struct ApiError {
  ErrorCode code = ErrorCode::kInternal;
  std::string message;
};

}  // namespace api
