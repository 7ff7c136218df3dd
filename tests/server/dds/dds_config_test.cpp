// robotd's `dds` configuration section and its command-line flags (docs/config.md, docs/dds.md):
// strict like the rest of Config, flags over the file.

#include <gtest/gtest.h>

#include "server/daemon/config.hpp"

namespace {

using server::daemon::ConfigError;
using server::daemon::parse_config;

TEST(DdsConfig, DefaultsAndValuesAreReadAndLogged) {
  const auto d = server::daemon::Config();
  EXPECT_TRUE(d.dds.enabled);
  EXPECT_EQ(d.dds.domain_id, 0);
  EXPECT_EQ(d.dds.robot_name, "robot");
  EXPECT_EQ(d.dds.config, "");
  const auto c = parse_config(
      R"({"dds": {"enabled": false, "domain_id": 42, "robot_name": "fleet/r1", "config": "file:///x.xml"}})");
  EXPECT_FALSE(c.dds.enabled);
  EXPECT_EQ(c.dds.domain_id, 42);
  EXPECT_EQ(c.dds.robot_name, "fleet/r1");
  EXPECT_EQ(c.dds.config, "file:///x.xml");
  bool logged = false;
  for (const auto& line : server::daemon::describe(c))
    if (line.rfind("dds.domain_id = 42", 0) == 0) logged = true;
  EXPECT_TRUE(logged);
}

TEST(DdsConfig, UnknownKeysWrongTypesAndBadValuesAreRejectedWithTheKeyPath) {
  auto message = [](const char* text) {
    try {
      parse_config(text);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_NE(message(R"({"dds": {"domain": 1}})").find("dds.domain is not a known key"), std::string::npos);
  EXPECT_NE(message(R"({"dds": {"domain_id": 233}})").find("dds.domain_id"), std::string::npos);
  EXPECT_NE(message(R"({"dds": {"domain_id": "1"}})").find("dds.domain_id"), std::string::npos);
  EXPECT_NE(message(R"({"dds": {"enabled": 1}})").find("dds.enabled"), std::string::npos);
  EXPECT_NE(message(R"({"dds": {"robot_name": "robot-1"}})").find("dds.robot_name"), std::string::npos);
}

TEST(DdsConfig, FlagsOverrideTheFile) {
  const char* argv[] = {"robotd", "--robot-name", "r7", "--dds-domain", "12"};
  const auto cl = server::daemon::parse_command_line(5, argv);
  const auto c = server::daemon::resolve_config(cl, nullptr);
  EXPECT_EQ(c.dds.robot_name, "r7");
  EXPECT_EQ(c.dds.domain_id, 12);
  const char* bad_domain[] = {"robotd", "--dds-domain", "233"};
  EXPECT_THROW(server::daemon::parse_command_line(3, bad_domain), ConfigError);
  const char* bad_name[] = {"robotd", "--robot-name", "9lives"};
  EXPECT_THROW(server::daemon::resolve_config(server::daemon::parse_command_line(3, bad_name), nullptr), ConfigError);
}

}  // namespace
