#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "server/daemon/config.hpp"

namespace {

using server::daemon::CommandLine;
using server::daemon::Config;
using server::daemon::ConfigError;
using server::daemon::parse_config;

std::string error_of(const std::string& text) {
  try {
    parse_config(text);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(DaemonConfigTest, DefaultsAreTheEmbeddedSimConfiguration) {
  const Config c = parse_config("{}");
  EXPECT_EQ(c.source.kind, server::daemon::SourceKind::kSim);
  EXPECT_EQ(c.source.scenario, "in_ge_quad");
  EXPECT_EQ(c.source.seed, 1u);
  EXPECT_DOUBLE_EQ(c.source.speed_factor, 1.0);
  EXPECT_TRUE(c.source.render);  // the navigator needs depth frames
  EXPECT_TRUE(c.nav_enabled);
  EXPECT_EQ(c.drive.transport, server::daemon::Transport::kSim);
  EXPECT_EQ(c.drive.left_node_id, 1);
  EXPECT_EQ(c.drive.right_node_id, 2);
  EXPECT_FALSE(c.drive.wheel_radius_m.has_value());
  EXPECT_DOUBLE_EQ(c.drive.max_linear_mps, 1.0);
  EXPECT_DOUBLE_EQ(c.drive.max_angular_radps, 2.0);
  EXPECT_DOUBLE_EQ(c.drive.watchdog_s, 0.5);
  EXPECT_EQ(c.api.listen, "127.0.0.1:8080");
  EXPECT_TRUE(c.api.token.empty());
  EXPECT_FALSE(c.api.doc_root.empty());
  EXPECT_EQ(c.log_level, server::daemon::LogLevel::kInfo);
  EXPECT_FALSE(c.trajectory_path.has_value());
  // Every key gets a start-up line.
  EXPECT_GE(server::daemon::describe(c).size(), 20u);
}

TEST(DaemonConfigTest, TheExampleFileLoads) {
  const Config c = server::daemon::load_config_file(std::string(ROBOT_DOCS_DIR) + "/robotd.example.json");
  EXPECT_EQ(c.source.scenario, "in_ge_quad");
  EXPECT_EQ(c.api.listen, "127.0.0.1:8080");
  EXPECT_FALSE(c.api.doc_root.empty());
  ASSERT_TRUE(c.trajectory_path.has_value());
}

TEST(DaemonConfigTest, UnknownKeysAreRejectedWithTheirPath) {
  EXPECT_NE(error_of(R"({"drive": {"max_speed": 1}})").find("drive.max_speed"), std::string::npos);
  EXPECT_NE(error_of(R"({"sauce": {}})").find("sauce"), std::string::npos);
  EXPECT_NE(error_of(R"({"api": {"listen": "1.2.3.4:5", "tokn": "x"}})").find("api.tokn"), std::string::npos);
}

TEST(DaemonConfigTest, WrongTypesAreRejected) {
  EXPECT_NE(error_of(R"({"drive": {"max_linear_mps": "fast"}})").find("drive.max_linear_mps"), std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"seed": 1.5}})").find("source.seed"), std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"render": 1}})").find("source.render"), std::string::npos);
  EXPECT_NE(error_of(R"({"api": 3})").find("api"), std::string::npos);
  EXPECT_NE(error_of(R"({"drive": {"watchdog_s": -1}})").find("drive.watchdog_s"), std::string::npos);
  EXPECT_NE(error_of(R"({"drive": {"left_node_id": 200}})").find("drive.left_node_id"), std::string::npos);
  EXPECT_NE(error_of("{ not json").find("JSON"), std::string::npos);
}

TEST(DaemonConfigTest, TheVisualPipelinesTurnRenderingOnAndRefuseItOff) {
  using server::daemon::Pipeline;
  EXPECT_TRUE(server::daemon::parse_config("{}").source.render);  // the navigator needs depth
  EXPECT_FALSE(server::daemon::parse_config(R"({"nav": {"enabled": false}})").source.render);
  EXPECT_NE(error_of(R"({"source": {"render": false}})").find("nav.enabled"), std::string::npos);
  EXPECT_FALSE(server::daemon::parse_config(R"({"source": {"render": false}, "nav": {"enabled": false}})").source.render);
  const Config omff = server::daemon::parse_config(R"({"pipeline": "omff"})");
  EXPECT_EQ(omff.pipeline, Pipeline::kOmff);
  EXPECT_TRUE(omff.source.render);
  EXPECT_EQ(server::daemon::parse_config(R"({"pipeline": "ims"})").pipeline, Pipeline::kIms);
  EXPECT_NE(error_of(R"({"pipeline": "ims", "source": {"render": false}})").find("source.render"), std::string::npos);
}

TEST(DaemonConfigTest, BadEnumValuesAreRejected) {
  EXPECT_NE(error_of(R"({"source": {"kind": "lidar"}})").find("source.kind"), std::string::npos);
  EXPECT_NE(error_of(R"({"logging": {"level": "loud"}})").find("logging.level"), std::string::npos);
  EXPECT_NE(error_of(R"({"drive": {"transport": "ethercat"}})").find("drive.transport"), std::string::npos);
  EXPECT_NE(error_of(R"({"pipeline": "orbslam"})").find("pipeline"), std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"kind": "camera"}})").find("use \"ros2\""), std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"kind": "dataset"}})").find("source.dataset_path"), std::string::npos);
}

TEST(DaemonConfigTest, TheLiveSourcesTakeTypeOrKindAndTheirOwnKeys) {
  using server::daemon::SourceKind;
  const Config a = server::daemon::parse_config(R"({"source": {"type": "ros2"}})");
  EXPECT_EQ(a.source.kind, SourceKind::kRos2);
  EXPECT_EQ(a.source.color_topic, "/camera/color/image_raw");  // the RealSense driver's names
  EXPECT_EQ(a.source.depth_topic, "/camera/aligned_depth_to_color/image_raw");
  EXPECT_EQ(a.source.camera_info_topic, "/camera/color/camera_info");
  EXPECT_EQ(a.source.imu_topic, "/camera/imu");
  EXPECT_EQ(server::daemon::parse_config(R"({"source": {"kind": "ros2", "type": "ros2"}})").source.kind, SourceKind::kRos2);
  EXPECT_EQ(server::daemon::parse_config(R"({"source": {"type": "dataset", "dataset_path": "/x"}})").source.kind,
            SourceKind::kDataset);
  const Config b = server::daemon::parse_config(
      R"({"source": {"type": "ros2", "color_topic": "cam/rgb", "depth_topic": "", "reliable": true,
                     "pair_tolerance_s": 0.01, "wheels_topic": "/base/joint_states", "left_wheel_joint": "l",
                     "right_wheel_joint": "r", "max_stamp_age_s": 2, "max_stamp_lead_s": 0.1, "stream_timeout_s": 1}})");
  EXPECT_EQ(b.source.color_topic, "cam/rgb");
  EXPECT_TRUE(b.source.depth_topic.empty());
  EXPECT_TRUE(b.source.reliable);
  EXPECT_DOUBLE_EQ(b.source.stream_timeout_s, 1.0);
  const Config v = server::daemon::parse_config(
      R"({"source": {"type": "v4l2", "color_device": "/dev/video4", "depth_device": "/dev/video2",
                     "depth_registered": true,
                     "calibration_path": "/etc/robotd/calibration.json", "width": 848, "height": 480, "fps": 15}})");
  EXPECT_EQ(v.source.kind, SourceKind::kV4l2);
  EXPECT_EQ(v.source.depth_device, "/dev/video2");
  EXPECT_TRUE(v.source.depth_registered);
  // V4L2 depth is used as registered to color: a depth node without depth_registered is refused.
  EXPECT_NE(error_of(R"({"source": {"type": "v4l2", "depth_device": "/dev/video2", "calibration_path": "/c.json"}})")
                .find("source.depth_device needs source.depth_registered true"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"type": "ros2", "depth_registered": true}})").find("source.depth_registered applies"),
            std::string::npos);
  EXPECT_EQ(v.source.width, 848);

  EXPECT_NE(error_of(R"({"source": {"kind": "sim", "type": "ros2"}})").find("source.type is \"ros2\" but source.kind is \"sim\""),
            std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"type": "v4l2", "color_topic": "/x"}})").find("source.color_topic applies to source type \"ros2\" only"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"type": "ros2", "color_device": "/dev/video0"}})").find("source.color_device"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"kind": "sim", "calibration_path": "/x"}})").find("source.calibration_path applies"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"type": "v4l2"}})").find("source.calibration_path is required"), std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"type": "ros2", "color_topic": ""}})").find("source.color_topic cannot be empty"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"type": "ros2", "imu_topic": "/camera/9imu"}})").find("source.imu_topic is invalid"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"type": "ros2", "pair_tolerance_s": 0}})").find("source.pair_tolerance_s must be > 0"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"type": "webcam"}})").find("source.type"), std::string::npos);
}

TEST(DaemonConfigTest, SlamLoopAndMapKeys) {
  const Config d = parse_config("{}");
  EXPECT_TRUE(d.slam.loop);
  EXPECT_TRUE(d.slam.load_map.empty());
  EXPECT_TRUE(d.slam.save_map.empty());
  const Config c = parse_config(
      R"({"pipeline": "omff", "slam": {"loop": true, "load_map": "/maps/lab.map", "save_map": "/maps/lab2.map"}})");
  EXPECT_TRUE(c.slam.loop);
  EXPECT_EQ(c.slam.load_map, "/maps/lab.map");
  EXPECT_EQ(c.slam.save_map, "/maps/lab2.map");
  EXPECT_FALSE(parse_config(R"({"pipeline": "ims", "slam": {"loop": false}})").slam.loop);
  const auto lines = server::daemon::describe(c);
  EXPECT_NE(std::find(lines.begin(), lines.end(), "slam.load_map = /maps/lab.map"), lines.end());

  // Bad values name the key.
  EXPECT_NE(error_of(R"({"slam": {"loop": "yes"}})").find("slam.loop must be a boolean"), std::string::npos);
  EXPECT_NE(error_of(R"({"slam": {"load_map": 3}})").find("slam.load_map must be a string"), std::string::npos);
  EXPECT_NE(error_of(R"({"slam": {"closing": true}})").find("slam.closing is not a known key"), std::string::npos);
  EXPECT_NE(error_of(R"({"slam": []})").find("slam must be an object"), std::string::npos);
  // A map needs a pipeline that keeps one, with loop closure on.
  EXPECT_NE(error_of(R"({"slam": {"load_map": "a.map"}})").find("slam.load_map needs a visual pipeline"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"pipeline": "odometry", "slam": {"save_map": "a.map"}})").find("slam.save_map needs a visual pipeline"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"pipeline": "omff", "slam": {"loop": false, "save_map": "a.map"}})")
                .find("slam.save_map needs slam.loop true"),
            std::string::npos);
  // Empty paths are "none".
  EXPECT_EQ(error_of(R"({"slam": {"load_map": "", "save_map": ""}})"), "");
}

TEST(DaemonConfigTest, FlagBeatsEnvBeatsFile) {
  const std::string path = ::testing::TempDir() + "/robotd_precedence.json";
  {
    FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(R"({"api": {"listen": "0.0.0.0:9000", "token": "file-token"}})", f);
    std::fclose(f);
  }
  const char* argv_file[] = {"robotd", "--config", path.c_str()};
  const CommandLine file_only = server::daemon::parse_command_line(3, argv_file);
  EXPECT_EQ(server::daemon::resolve_config(file_only, nullptr).api.token, "file-token");
  EXPECT_EQ(server::daemon::resolve_config(file_only, nullptr).api.listen, "0.0.0.0:9000");
  EXPECT_EQ(server::daemon::resolve_config(file_only, "env-token").api.token, "env-token");
  EXPECT_EQ(server::daemon::resolve_config(file_only, "").api.token, "file-token");  // empty env: unset

  const char* argv_flags[] = {"robotd", "--config", path.c_str(), "--token", "flag-token", "--listen", "127.0.0.1:1"};
  const CommandLine flags = server::daemon::parse_command_line(7, argv_flags);
  const Config c = server::daemon::resolve_config(flags, "env-token");
  EXPECT_EQ(c.api.token, "flag-token");
  EXPECT_EQ(c.api.listen, "127.0.0.1:1");

  const char* argv_bad[] = {"robotd", "--frobnicate"};
  EXPECT_THROW(server::daemon::parse_command_line(2, argv_bad), ConfigError);
  const char* argv_missing[] = {"robotd", "--token"};
  EXPECT_THROW(server::daemon::parse_command_line(2, argv_missing), ConfigError);
}

TEST(DaemonConfigTest, AnEmptyTokenIsGeneratedAndNotKeptWithoutATokenFile) {
  using server::daemon::TokenOrigin;
  Config c;
  EXPECT_EQ(server::daemon::ensure_token(c, ""), TokenOrigin::kGenerated);
  EXPECT_EQ(c.api.token.size(), 32u);
  const std::string first = c.api.token;
  EXPECT_EQ(server::daemon::ensure_token(c, ""), TokenOrigin::kGiven);
  EXPECT_EQ(c.api.token, first);
}

TEST(DaemonConfigTest, AGeneratedTokenIsSavedAndLoadedAtTheNextStart) {
  using server::daemon::TokenOrigin;
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("robotd_token_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const std::string file = (dir / "state" / "token").string();
  Config first;
  std::string warning;
  EXPECT_EQ(server::daemon::ensure_token(first, file, &warning), TokenOrigin::kGenerated);
  EXPECT_TRUE(warning.empty()) << warning;
  ASSERT_TRUE(fs::exists(file));
  EXPECT_EQ(fs::status(file).permissions() & fs::perms::all, fs::perms::owner_read | fs::perms::owner_write);
  Config second;
  EXPECT_EQ(server::daemon::ensure_token(second, file), TokenOrigin::kLoaded);
  EXPECT_EQ(second.api.token, first.api.token);
  // A given token wins and leaves the file alone.
  Config given;
  given.api.token = "from-the-flag";
  EXPECT_EQ(server::daemon::ensure_token(given, file), TokenOrigin::kGiven);
  EXPECT_EQ(given.api.token, "from-the-flag");
  // A damaged file is an error, not silently replaced.
  { std::ofstream(file, std::ios::trunc) << "has spaces in it\n"; }
  Config damaged;
  EXPECT_THROW(server::daemon::ensure_token(damaged, file), ConfigError);
  fs::remove_all(dir);
}

TEST(DaemonConfigTest, TheTokenFileDefaultsToTheStateFolderAndCanBeTurnedOff) {
  Config c;
  EXPECT_EQ(server::daemon::effective_token_file(c, "/xdg", "/home/u"), "/xdg/robotd/token");
  EXPECT_EQ(server::daemon::effective_token_file(c, nullptr, "/home/u"), "/home/u/.local/state/robotd/token");
  EXPECT_EQ(server::daemon::effective_token_file(c, nullptr, nullptr), "");
  c = server::daemon::parse_config(R"({"api": {"token_file": ""}})");
  EXPECT_EQ(server::daemon::effective_token_file(c, "/xdg", "/home/u"), "");
  c = server::daemon::parse_config(R"({"api": {"token_file": "/etc/robotd/token"}})");
  EXPECT_EQ(server::daemon::effective_token_file(c, "/xdg", "/home/u"), "/etc/robotd/token");
  EXPECT_THROW(server::daemon::parse_config(R"({"api": {"token_file": 3}})"), ConfigError);
}

}  // namespace
