#include <gtest/gtest.h>
#include <unistd.h>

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
  EXPECT_NE(error_of(R"({"source": {"kind": "camera"}})").find("not supported yet"), std::string::npos);
  EXPECT_NE(error_of(R"({"source": {"kind": "dataset"}})").find("source.dataset_path"), std::string::npos);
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
