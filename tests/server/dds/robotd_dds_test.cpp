// robotd and dds_echo as separate processes on the loopback interface (issue 8's "Done means"):
// poses arrive in a dds_echo process and follow the simulated robot; a cmd_vel published from
// this process moves it and stopping stops it within the deadman; three robotd on one domain are
// all seen; a bad DDS configuration leaves REST serving. Generous waits, no timing assertions.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <arpa/inet.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "dds_test_util.hpp"

namespace {

using namespace dds_test;
using Topic = server::dds::detail::Topic;

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A child process with stdout and stderr in files.
class Child {
 public:
  Child(std::vector<std::string> argv, const std::string& tag) {
    out_ = ::testing::TempDir() + "/" + tag + ".out";
    err_ = ::testing::TempDir() + "/" + tag + ".err";
    std::ofstream(out_, std::ios::trunc);  // before the fork: never read a previous run's output
    std::ofstream(err_, std::ios::trunc);
    pid_ = ::fork();
    if (pid_ == 0) {
      const int o = ::open(out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = ::open(err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(o, 1);
      ::dup2(e, 2);
      std::vector<char*> args;
      for (auto& a : argv) args.push_back(a.data());
      args.push_back(nullptr);
      ::execv(args[0], args.data());
      ::_exit(127);
    }
  }
  ~Child() { stop(); }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  /// Exit status (or -1 when still running after `timeout`).
  int wait(std::chrono::milliseconds timeout) {
    if (status_) return *status_;
    wait_until([this] {
      int st = 0;
      if (::waitpid(pid_, &st, WNOHANG) == pid_) status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      return status_.has_value();
    }, timeout);
    return status_.value_or(-1);
  }
  void stop() {
    if (pid_ <= 0 || status_) return;
    ::kill(pid_, SIGTERM);
    if (wait(10s) < 0) {
      ::kill(pid_, SIGKILL);
      wait(5s);
    }
  }
  std::string out() const { return read_file(out_); }
  std::string err() const { return read_file(err_); }

 private:
  pid_t pid_ = -1;
  std::optional<int> status_;
  std::string out_, err_;
};

// robotd in simulation with the loopback DDS configuration, HTTP on a free port.
class Robotd {
 public:
  Robotd(const std::string& name, std::uint32_t domain, const std::string& dds_config = loopback_uri()) {
    const std::string cfg = ::testing::TempDir() + "/robotd_dds_" + name + ".json";
    json c = {{"api", {{"listen", "127.0.0.1:0"}, {"token", "dds-test-token"}, {"token_file", ""}}},
              {"dds", {{"domain_id", domain}, {"config", dds_config}}}};
    std::ofstream(cfg) << c.dump(2);
    child_ = std::make_unique<Child>(
        std::vector<std::string>{ROBOTD_BIN, "--config", cfg, "--robot-name", name}, "robotd_" + name);
  }
  /// Waits for the dashboard line; returns the HTTP port (0 on failure).
  int wait_port(std::chrono::milliseconds timeout = 30s) {
    const std::regex re("dashboard http://127\\.0\\.0\\.1:([0-9]+)/");
    std::smatch m;
    wait_until([&] {
      const std::string out = child_->out();
      if (std::regex_search(out, m, re)) port_ = std::stoi(m[1]);
      return port_ != 0 || child_->wait(0ms) >= 0;
    }, timeout);
    return port_;
  }
  Child& child() { return *child_; }

 private:
  std::unique_ptr<Child> child_;
  int port_ = 0;
};

// GET on 127.0.0.1:port; returns (status, body), status 0 on failure.
std::pair<int, std::string> http_get(int port, const std::string& path) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return {0, ""};
  }
  const std::string req = "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  if (::send(fd, req.data(), req.size(), 0) < 0) {
    ::close(fd);
    return {0, ""};
  }
  std::string resp;
  char buf[4096];
  for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) resp.append(buf, static_cast<std::size_t>(n));
  ::close(fd);
  const auto sp = resp.find(' ');
  const auto body = resp.find("\r\n\r\n");
  if (sp == std::string::npos || body == std::string::npos) return {0, ""};
  return {std::atoi(resp.c_str() + sp + 1), resp.substr(body + 4)};
}

std::vector<json> json_lines(const std::string& text) {
  std::vector<json> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(json::parse(line));
  return out;
}

double xy_distance(const json& a, const json& b) {
  const auto& pa = a["pose"]["position"];
  const auto& pb = b["pose"]["position"];
  return std::hypot(pa["x"].get<double>() - pb["x"].get<double>(), pa["y"].get<double>() - pb["y"].get<double>());
}

class RobotdDdsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { use_loopback(); }
};

TEST_F(RobotdDdsTest, PosesReachDdsEchoAndFollowTheRobotThatCmdVelFromAnotherProcessMoves) {
  const std::uint32_t domain = test_domain(3);
  const std::string name = unique_name("rd");
  Robotd robotd(name, domain);
  ASSERT_GT(robotd.wait_port(), 0) << robotd.child().err();

  Pub cmd(domain, name, Topic::kCmdVel);
  Sub pose(domain, name, Topic::kPose);
  Sub state(domain, name, Topic::kState);
  ASSERT_TRUE(cmd.wait_matched(10s)) << robotd.child().err();
  ASSERT_TRUE(pose.wait_matched(10s));
  ASSERT_FALSE(pose.wait_for(3).empty());

  // dds_echo (its own process) prints 60 poses (2 s at 30 Hz) while cmd_vel drives the robot.
  Child echo({DDS_ECHO_BIN, "--robot-name", name, "--topic", "pose", "--dds-domain", std::to_string(domain),
              "--count", "60", "--timeout", "30"},
             "dds_echo_" + name);
  std::this_thread::sleep_for(500ms);  // let it discover robotd (it keeps reading until 60 anyway)
  for (int i = 0; i < 25; ++i) {       // 2.5 s at 10 Hz, 0.3 m/s straight
    ASSERT_TRUE(cmd.twist(0.3, 0.0));
    std::this_thread::sleep_for(100ms);
  }
  const auto last_cmd = std::chrono::steady_clock::now();
  ASSERT_EQ(echo.wait(30s), 0) << echo.err();
  const std::vector<json> lines = json_lines(echo.out());
  ASSERT_EQ(lines.size(), 60u);
  for (const json& l : lines) {
    EXPECT_EQ(l["topic"], "rt/" + name + "/pose");
    EXPECT_EQ(l["type"], "geometry_msgs/msg/PoseStamped");
    EXPECT_EQ(l["data"]["header"]["frame_id"], "map");
  }
  EXPECT_GT(xy_distance(lines.front()["data"], lines.back()["data"]), 0.2) << "the echoed poses did not move";

  // Stop: after the deadman (0.5 s) and the ramp down, the poses stand still and v is 0.
  std::this_thread::sleep_until(last_cmd + 1500ms);
  pose.take();
  state.take();
  const auto still = pose.wait_for(20, 3000ms);
  ASSERT_GE(still.size(), 10u);
  EXPECT_LT(xy_distance(still.front(), still.back()), 0.01) << "still moving after the deadman";
  const auto st = state.wait_for(1, 3000ms);
  ASSERT_FALSE(st.empty());
  EXPECT_LT(std::abs(st.back()["linear_mps"].get<double>()), 0.02);
  EXPECT_EQ(st.back()["name"], name);

  // The published pose is the robot's: close to the simulator's ground truth (REST /state).
  const auto [status, body] = http_get(robotd.wait_port(), "/api/v1/state");
  ASSERT_EQ(status, 200) << body;
  const json rest = json::parse(body);
  const double gx = rest["ground_truth"]["x"].get<double>(), gy = rest["ground_truth"]["y"].get<double>();
  const auto& p = still.back()["pose"]["position"];
  EXPECT_LT(std::hypot(p["x"].get<double>() - gx, p["y"].get<double>() - gy), 0.15);
}

// The value of a Prometheus line `name` (exact, labels included) in a /metrics body; -1 if absent.
double metric(const std::string& body, const std::string& name) {
  std::istringstream in(body);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(name + " ", 0) == 0) return std::stod(line.substr(name.size() + 1));
  return -1.0;
}

TEST_F(RobotdDdsTest, GoalPoseGoesToTheGoalRegistryAndBadCommandsAreCountedInMetrics) {
  const std::uint32_t domain = test_domain(6);
  const std::string name = unique_name("rdgoal");
  Robotd robotd(name, domain);
  const int port = robotd.wait_port();
  ASSERT_GT(port, 0) << robotd.child().err();
  Pub goal(domain, name, Topic::kGoalPose);
  Pub cmd(domain, name, Topic::kCmdVel);
  ASSERT_TRUE(goal.wait_matched(10s));
  ASSERT_TRUE(cmd.wait_matched(10s));
  ASSERT_TRUE(goal.pose("odom", 1.0, 1.0, 0.0));  // wrong frame: refused
  ASSERT_TRUE(goal.pose("map", 1.5, -0.5, 0.3));  // accepted: the registry's first goal, g-1
  // cmd_vel is best effort: a sample sent before robotd's reader has matched this writer is lost,
  // so send the bad pair until robotd has counted both.
  std::string body;
  ASSERT_TRUE(wait_until([&] {
    cmd.twist(std::nan(""), 0.0);
    cmd.twist(50.0, 0.0);
    std::this_thread::sleep_for(100ms);
    body = http_get(port, "/api/v1/metrics").second;
    return metric(body, "robotd_dds_goal_pose_total{result=\"accepted\"}") >= 1 &&
           metric(body, "robotd_dds_cmd_vel_total{result=\"rejected_out_of_range\"}") >= 1 &&
           metric(body, "robotd_dds_cmd_vel_total{result=\"rejected_non_finite\"}") >= 1;
  }, 15000ms)) << body;
  EXPECT_EQ(metric(body, "robotd_dds_goal_pose_total{result=\"rejected_frame\"}"), 1.0);
  EXPECT_EQ(metric(body, "robotd_dds_cmd_vel_total{result=\"accepted\"}"), 0.0);
  // The arbiter counted each non-finite one too, as for REST and WebSocket input.
  EXPECT_EQ(metric(body, "robotd_arbiter_rejected_non_finite_total"),
            metric(body, "robotd_dds_cmd_vel_total{result=\"rejected_non_finite\"}"));
  const auto [status, g] = http_get(port, "/api/v1/goals/g-1");
  ASSERT_EQ(status, 200) << g;
  const json j = json::parse(g);
  EXPECT_DOUBLE_EQ(j["x"].get<double>(), 1.5);
  EXPECT_DOUBLE_EQ(j["y"].get<double>(), -0.5);
  EXPECT_NEAR(j["yaw"].get<double>(), 0.3, 1e-9);
  EXPECT_EQ(http_get(port, "/api/v1/goals/g-2").first, 404);  // the wrong-frame goal never got there
}

TEST_F(RobotdDdsTest, BadDdsConfigurationIsReportedAndRestKeepsServing) {
  const std::string name = unique_name("rdbad");
  Robotd robotd(name, test_domain(4),
                "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"no_such_if0\"/>"
                "</Interfaces></General></Domain></CycloneDDS>");
  const int port = robotd.wait_port();
  ASSERT_GT(port, 0) << robotd.child().err();
  EXPECT_NE(robotd.child().err().find("DDS unavailable"), std::string::npos) << robotd.child().err();
  const auto [status, body] = http_get(port, "/api/v1/health");
  EXPECT_EQ(status, 200) << body;
  const auto [s2, state] = http_get(port, "/api/v1/state");
  EXPECT_EQ(s2, 200);
  EXPECT_TRUE(json::parse(state).contains("pose"));
}

TEST_F(RobotdDdsTest, ThreeRobotsOnOneDomainAreAllSeenWithoutGaps) {
  const std::uint32_t domain = test_domain(5);
  std::vector<std::string> names;
  std::vector<std::unique_ptr<Robotd>> robots;
  for (int i = 1; i <= 3; ++i) {
    names.push_back(unique_name("fleet" + std::to_string(i)));
    robots.push_back(std::make_unique<Robotd>(names.back(), domain));
  }
  std::vector<std::unique_ptr<Sub>> subs;
  for (std::size_t i = 0; i < 3; ++i) {
    ASSERT_GT(robots[i]->wait_port(), 0) << robots[i]->child().err();
    subs.push_back(std::make_unique<Sub>(domain, names[i], Topic::kState, /*keep_all=*/true));
  }
  for (auto& s : subs) ASSERT_TRUE(s->wait_matched(10s));
  std::this_thread::sleep_for(500ms);
  for (auto& s : subs) s->take();  // from here on, every state counts
  std::vector<std::vector<json>> got(3);
  const auto end = std::chrono::steady_clock::now() + 4s;
  while (std::chrono::steady_clock::now() < end) {
    for (std::size_t i = 0; i < 3; ++i)
      for (auto& j : subs[i]->take()) got[i].push_back(std::move(j));
    std::this_thread::sleep_for(20ms);
  }
  for (std::size_t i = 0; i < 3; ++i) {
    ASSERT_GE(got[i].size(), 60u) << names[i];  // ~120 at 30 Hz
    std::uint64_t gaps = 0;
    std::string where;
    for (std::size_t k = 1; k < got[i].size(); ++k) {
      const auto a = got[i][k - 1]["seq"].get<std::uint64_t>(), b = got[i][k]["seq"].get<std::uint64_t>();
      if (b != a + 1) {
        ++gaps;
        where += " " + std::to_string(a) + "->" + std::to_string(b);
      }
    }
    EXPECT_EQ(gaps, 0u) << names[i] << ":" << where << "\n" << robots[i]->child().err();
    EXPECT_EQ(got[i].back()["name"], names[i]);
  }
}

}  // namespace
