// A live stream that stops stops a robot under navigation (issue 11, the lost-tracking rule):
// robotd with the ros2 source, its wheels on CAN over the UDP tunnel to a drive_sim process (the
// simulated CiA 402 drives), the odometry pipeline (encoders from the drive, IMU and camera from
// dds_play, on loopback) and the navigator driving to a goal ahead. When dds_play is stopped the
// streams time out: /state says tracking lost, the wheels come to rest and the goal is aborted.

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "drive/can/udp_tunnel.hpp"
#include "live_test_util.hpp"
#include "server/daemon/daemon.hpp"

namespace {

using namespace std::chrono_literals;
using server::daemon::Config;
using server::daemon::Daemon;

using live_test::end;
using live_test::spawn;

TEST(Ros2NavStopTest, AStoppedStreamStopsTheRobotUnderNavigation) {
  const live_test::fs::path dir = live_test::record("robotd_live_nav_in_ge_quad", 10.0);  // dds_play is stopped midway
  // The master's UDP port: taken by the kernel, then given to robotd.
  std::string master;
  {
    drive::UdpTunnelOptions probe;
    probe.bind = drive::UdpEndpoint::parse("127.0.0.1:0");
    probe.peer = drive::UdpEndpoint::parse("127.0.0.1:9");
    drive::UdpTunnelBus bus(probe);
    ASSERT_FALSE(bus.start());
    master = bus.local_endpoint().to_string();
    bus.stop();
  }
  int out[2];
  ASSERT_EQ(::pipe(out), 0);
  const pid_t sim = spawn({DRIVE_SIM_BIN, "--bind", "127.0.0.1:0", "--peer", master, "--status-s", "0"}, out[1]);
  ::close(out[1]);
  ASSERT_GT(sim, 0);
  FILE* from_sim = ::fdopen(out[0], "r");
  std::string sim_at;
  char line[256] = {};
  while (sim_at.empty() && std::fgets(line, sizeof line, from_sim)) {
    const std::string l(line);
    const auto at = l.find("ready on ");
    if (at != std::string::npos) sim_at = l.substr(at + 9, l.find_first_of("\r\n", at) - at - 9);
  }
  ASSERT_FALSE(sim_at.empty()) << "drive_sim did not report its port";

  const std::string name = "navstop_" + std::to_string(::getpid());
  const std::uint32_t domain = live_test::test_domain(11);
  Config c = live_test::ros2_config(dir, name, domain);
  c.pipeline = server::daemon::Pipeline::kOdometry;  // tracks as long as the samples come
  c.nav_enabled = true;
  c.drive.transport = server::daemon::Transport::kUdp;
  c.drive.udp_bind = master;
  c.drive.udp_peer = sim_at;
  std::mutex m;
  std::vector<std::string> aborted;
  {
    Daemon d(c, live_test::stderr_logger());
    d.set_goal_progress_listener([&](const std::string& id, api::GoalStatus s, const std::string& reason, double, double) {
      if (s == api::GoalStatus::kAborted) {
        std::lock_guard l(m);
        aborted.push_back(id + ": " + reason);
      }
    });
    ASSERT_EQ(d.start(), "");
    const pid_t play = spawn({DDS_PLAY_BIN, dir.string(), "--robot-name", name, "--dds-domain",
                              std::to_string(domain), "--config", live_test::loopback_uri(), "--wait-subscriber", "10"},
                             -1);
    ASSERT_GT(play, 0);
    // Tracking once the samples flow; then a goal 1.5 m ahead of the estimate.
    const auto tracking = [&] { return d.state_bus().state().value.tracking == api::TrackingState::kTracking; };
    for (int i = 0; i < 100 && !tracking(); ++i) std::this_thread::sleep_for(100ms);
    ASSERT_TRUE(tracking());
    const api::Pose p = d.state_bus().state().value.pose;
    api::Goal g;
    g.id = "g1";
    g.x = p.x + 1.5 * std::cos(p.yaw);
    g.y = p.y + 1.5 * std::sin(p.yaw);
    g.yaw = p.yaw;
    ASSERT_EQ(d.start_goal(g), "");
    double v_max = 0.0;
    for (int i = 0; i < 40; ++i) {  // 4 s of driving
      std::this_thread::sleep_for(100ms);
      v_max = std::max(v_max, std::abs(d.drive_state()->actual.v_mps));
    }
    EXPECT_GT(v_max, 0.05) << "the navigator did not drive";
    end(play);  // the camera and the IMU stop
    // Within the stream timeout (0.5 s) + the navigator's period + the ramp down: standing.
    std::this_thread::sleep_for(500ms);
    EXPECT_EQ(d.state_bus().state().value.tracking, api::TrackingState::kLost);
    bool still = false;
    for (int i = 0; i < 30 && !still; ++i) {
      std::this_thread::sleep_for(100ms);
      const auto ds = d.drive_state();
      still = std::abs(ds->actual.v_mps) < 0.01 && std::abs(ds->actual.omega_radps) < 0.02;
    }
    EXPECT_TRUE(still) << "the wheels still turn after the streams stopped";
    std::this_thread::sleep_for(1500ms);  // the navigator aborts after 1 s without tracking
    {
      std::lock_guard l(m);
      ASSERT_EQ(aborted.size(), 1u);
      EXPECT_NE(aborted[0].find("g1"), std::string::npos) << aborted[0];
    }
    d.stop();
  }
  end(sim);
  std::fclose(from_sim);
}

}  // namespace
