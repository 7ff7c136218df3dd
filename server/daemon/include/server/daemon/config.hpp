#pragma once
/// @file
/// server::daemon::Config: robotd's configuration, loaded from strict JSON (unknown keys and wrong
/// types rejected with the key's path), every key documented with its unit and default here and in
/// docs/config.md. Flag > environment > file for the listen address and the token.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "server/daemon/logger.hpp"

namespace server::daemon {

/// A bad configuration file, value or command line; the message names the key path.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Where the sensors come from. kCamera is the old name's placeholder (an error pointing at
/// kRos2 / kV4l2).
enum class SourceKind : std::uint8_t { kSim, kDataset, kCamera, kRos2, kV4l2 };
/// The estimation pipeline (slam::create_system's names).
enum class Pipeline : std::uint8_t { kOdometry, kOmff, kIms };
const char* to_string(Pipeline pipeline);
enum class Transport : std::uint8_t { kSim, kSocketCan, kUdp };

const char* to_string(SourceKind kind);
const char* to_string(Transport transport);

/// `source`: selected by `kind` or its synonym `type` (both given must agree). Keys of the live
/// sources (ros2, v4l2) are errors under another type; docs/config.md "Live sources".
struct SourceConfig {
  SourceKind kind = SourceKind::kSim;  ///< "sim" | "dataset" | "ros2" | "v4l2" (default: "sim")
  std::string scenario = "in_ge_quad";  ///< sim: the named scenario (default: "in_ge_quad")
  std::uint64_t seed = 1;               ///< sim: random seed (default: 1)
  double speed_factor = 1.0;            ///< sim: sim seconds per wall second, > 0 (default: 1)
  /// sim: render camera frames. Rendering costs a core, so it is off for the odometry pipeline
  /// and on (it must be) for the visual ones and the navigator. (default: true when either runs
  /// on the simulator, which the embedded default does; false otherwise)
  bool render = false;
  std::string dataset_path;  ///< dataset: the recorded folder (required for kind "dataset")
  double replay_rate = 1.0;  ///< dataset: replay speed, x real time, > 0 (default: 1)

  // ---- live sources (ros2, v4l2) ----
  /// calibration.json (docs/dataset-format.md): extrinsics, wheels, noise, and the intrinsics
  /// (ros2: unless CameraInfo gives them). "": the built-in defaults, with a warning; required
  /// for v4l2. (default: "")
  std::string calibration_path;
  double pair_tolerance_s = 0.015;  ///< color-depth pairing window (s), > 0 (default: 0.015)
  double stream_timeout_s = 0.5;    ///< a stream silent this long is down (s), > 0 (default: 0.5)
  // ros2: ROS 2 topic names ("" switches a stream off; relative names under /<dds.robot_name>/)
  std::string color_topic = "/camera/color/image_raw";
  std::string depth_topic = "/camera/aligned_depth_to_color/image_raw";
  std::string camera_info_topic = "/camera/color/camera_info";
  std::string imu_topic = "/camera/imu";
  std::string wheels_topic = "/joint_states";  ///< JointState; unused when a CAN drive gives the wheels
  std::string left_wheel_joint = "left_wheel_joint";
  std::string right_wheel_joint = "right_wheel_joint";
  bool reliable = false;            ///< ros2: reliable readers (default: false, best effort)
  double max_stamp_age_s = 1.0;     ///< ros2: older stamps rejected (s), > 0 (default: 1)
  double max_stamp_lead_s = 0.5;    ///< ros2: stamps further ahead rejected (s), > 0 (default: 0.5)
  // v4l2
  std::string color_device = "/dev/video0";  ///< v4l2: the color node (default: "/dev/video0")
  std::string depth_device;   ///< v4l2: the RealSense Z16 depth node; "": none (default: "")
  int width = 640;            ///< v4l2: capture size (px) (default: 640)
  int height = 480;           ///< v4l2: (px) (default: 480)
  double fps = 30.0;          ///< v4l2: frame rate (Hz), > 0 (default: 30)
  double depth_scale = 1000.0;  ///< v4l2: Z16 units per metre, > 0 (default: 1000, RealSense mm)
  /// v4l2: the depth node's image is registered to the color camera (pixel for pixel, as a camera
  /// that registers in hardware gives it). Required with a depth_device: robotd uses depth as
  /// registered and does not register it; a RealSense's Z16 node never is (default: false).
  bool depth_registered = false;
};

struct DriveSection {
  Transport transport = Transport::kSim;  ///< "sim" | "socketcan" | "udp" (default: "sim")
  std::string interface = "can0";         ///< socketcan: network interface (default: "can0")
  std::string udp_bind = "0.0.0.0:0";     ///< udp: local address:port (default: "0.0.0.0:0")
  std::string udp_peer;                   ///< udp: peer address:port (required for "udp")
  int left_node_id = 1;                   ///< CANopen node id, 1..127 (default: 1)
  int right_node_id = 2;                  ///< CANopen node id, 1..127 (default: 2)
  std::optional<double> wheel_radius_m;   ///< (m) default: the source's calibration
  std::optional<double> track_width_m;    ///< (m) default: the source's calibration
  double max_linear_mps = 1.0;            ///< |v| limit (m/s) (default: 1.0)
  double max_angular_radps = 2.0;         ///< |omega| limit (rad/s) (default: 2.0)
  double watchdog_s = 0.5;                ///< drive watchdog and teleop deadman (s) (default: 0.5)
};

struct ApiSection {
  std::string listen = "127.0.0.1:8080";  ///< HOST:PORT (default: "127.0.0.1:8080")
  std::string token;                      ///< bearer token; empty: from token_file or generated
  /// Where a generated token is kept so that it survives restarts (read when api.token is empty;
  /// written, mode 0600, when it had to be generated). nullopt: the default,
  /// $XDG_STATE_HOME/robotd/token or ~/.local/state/robotd/token; "": not persisted.
  std::optional<std::string> token_file;
  std::string doc_root;                   ///< dashboard files (default: the source tree's web/)
};

/// DDS bridge (issue 8, docs/dds.md): topics rt/<robot_name>/{pose,odom,slip,state,cmd_vel,goal_pose}.
struct DdsSection {
  bool enabled = true;        ///< publish on DDS (default: true); off: no participant at all
  int domain_id = 0;          ///< DDS domain id, 0..232 (ROS_DOMAIN_ID) (default: 0); --dds-domain N
  std::string robot_name = "robot";  ///< the robot's namespace (default: "robot"); --robot-name NAME
  /// Cyclone DDS XML or file URI (as CYCLONEDDS_URI); empty: CYCLONEDDS_URI or Cyclone's defaults
  std::string config;
};

/// `slam`: loop closure and persistent maps of the visual pipelines (issue 9, docs/loop.md).
struct SlamSection {
  /// Loop closure (omff, ims): revisits correct the drift, lost tracking relocalizes in the
  /// whole run; the estimated trajectory is re-expressed on each correction. (default: true)
  bool loop = true;
  /// A map file written by slam.save_map (System::save_map) to localize in at start and after
  /// each pipeline restart; "": none. omff/ims with slam.loop only. (default: "")
  std::string load_map;
  /// Where the pipeline's map is written when robotd stops (unless it has no keyframe) and on
  /// POST /slam/map/save while it runs; "": not written. omff/ims with slam.loop only; its
  /// folder must exist. (default: "")
  std::string save_map;
};

struct Config {
  SourceConfig source;
  /// "odometry" (wheels + gyro), "omff" (RGB-D points, lines, planes), "ims" (camera + IMU +
  /// wheels with the slip factor). The visual ones need camera frames: source.render in
  /// simulation. (default: "odometry")
  Pipeline pipeline = Pipeline::kOdometry;
  SlamSection slam;
  DriveSection drive;
  ApiSection api;
  DdsSection dds;
  /// nav.enabled: run the navigator (sim source only: a dataset has no wheels). It needs depth
  /// frames, so in simulation it turns source.render on. (default: true)
  bool nav_enabled = true;
  LogLevel log_level = LogLevel::kInfo;  ///< logging.level (default: "info")
  std::optional<std::string> trajectory_path;  ///< output.trajectory_path: TUM file on stop

  Config();  ///< the embedded default (what robotd runs without --config)
};

/// Parses a configuration document; throws ConfigError naming the key path.
Config parse_config(const std::string& json_text);
/// Reads and parses a file; throws ConfigError (with the file name) when unreadable or invalid.
Config load_config_file(const std::filesystem::path& path);

/// robotd's command line.
struct CommandLine {
  std::optional<std::string> config_path;  ///< --config FILE
  std::optional<std::string> listen;       ///< --listen HOST:PORT
  std::optional<std::string> token;        ///< --token TOKEN
  std::optional<std::string> robot_name;   ///< --robot-name NAME (dds.robot_name)
  std::optional<int> dds_domain;           ///< --dds-domain N (dds.domain_id)
  bool version = false;                    ///< --version
  bool help = false;                       ///< --help / -h
};
/// Throws ConfigError on an unknown flag or a missing value.
CommandLine parse_command_line(int argc, const char* const* argv);
std::string usage();

/// The effective configuration: the file (or the default), then env ROBOTD_TOKEN (`env_token`,
/// nullptr when unset), then the flags. Precedence: flag > env > file.
Config resolve_config(const CommandLine& command_line, const char* env_token);

/// Where api.token came from.
enum class TokenOrigin : std::uint8_t {
  kGiven,      ///< flag, environment or config file
  kLoaded,     ///< read from api.token_file
  kGenerated,  ///< 32 random hex digits, saved to api.token_file when there is one
};
/// The token file in effect: api.token_file, or the default under $XDG_STATE_HOME (else
/// $HOME/.local/state); empty when persistence is off or there is no home.
std::string effective_token_file(const Config& config, const char* xdg_state_home, const char* home);
/// Fills an empty api.token: from `token_file` when it holds a valid token (1-256 printable
/// characters, no spaces), else with 32 random hex digits written to `token_file` (created with
/// its folder, mode 0600). An unreadable or invalid file is an error (ConfigError), never
/// silently replaced; a file that cannot be written is reported in `*warning` and the token is
/// used for this run only. `token_file` empty: no persistence.
TokenOrigin ensure_token(Config& config, const std::string& token_file, std::string* warning = nullptr);

/// One "key = value unit" line per key, for the start-up log (the token is masked).
std::vector<std::string> describe(const Config& config);

/// The library's version (the CMake project version).
const char* version();

}  // namespace server::daemon
