// robotd's loop-closure path end to end on loopback: a correction from the SLAM pipeline (put in
// by LoopInjector over the real odometry pipeline of the simulated robot, since a real loop
// needs a visual pipeline and a long looped run) re-expresses the served trajectory
// (GET /api/v1/trajectory: same seqs, new revision), reaches a WebSocket client as a "loop"
// event, is counted in /metrics and corrects output.trajectory_path; the published pose moves
// by the correction and nothing more; after a pipeline restart a correction touches only the new
// run's points; the navigator's grid (GET /map) moves with the correction. The map saved while
// running (POST /slam/map/save) loads, and its refusals are clear. Generous waits, no timing
// assertions.

#include <gtest/gtest.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <unistd.h>
#include <variant>
#include <vector>

#include "drive_for.hpp"
#include "server/daemon/daemon.hpp"
#include "server/daemon/testing/loop_injector.hpp"
#include "server/daemon/testing/scripted_pipelines.hpp"
#include "server/http/handlers.hpp"
#include "server/http/server.hpp"
#include "slam/geometry/stamped_pose.hpp"

namespace {

namespace beast = boost::beast;
namespace bhttp = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;
using server::daemon::Config;
using server::daemon::Daemon;
using server::daemon::Logger;
using server::daemon::LogLevel;
using server::daemon::testing::LoopInjector;

Logger quiet_logger() {
  return Logger(LogLevel::kWarn, [](LogLevel, const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); });
}

std::string http_body(std::uint16_t port, const std::string& target) {
  net::io_context ioc;
  tcp::socket socket(ioc);
  socket.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
  bhttp::request<bhttp::string_body> req{bhttp::verb::get, target, 11};
  req.set(bhttp::field::host, "127.0.0.1");
  bhttp::write(socket, req);
  beast::flat_buffer buffer;
  bhttp::response<bhttp::string_body> res;
  bhttp::read(socket, buffer, res);
  EXPECT_EQ(res.result_int(), 200) << target << ": " << res.body();
  return res.body();
}
json http_get(std::uint16_t port, const std::string& target) { return json::parse(http_body(port, target)); }

struct WsClient {
  explicit WsClient(std::uint16_t port) : ws(ioc) {
    net::connect(ws.next_layer(), std::vector<tcp::endpoint>{tcp::endpoint(net::ip::make_address("127.0.0.1"), port)});
    ws.handshake("127.0.0.1:" + std::to_string(port), "/api/v1/stream");
  }
  void send(const json& j) { ws.write(net::buffer(j.dump())); }
  json read_type(const std::string& type) {
    for (;;) {
      beast::flat_buffer b;
      ws.read(b);
      json j = json::parse(beast::buffers_to_string(b.data()));
      if (j.value("type", "") == type) return j;
    }
  }
  net::io_context ioc;
  websocket::stream<tcp::socket> ws;
};

using server::daemon::test::drive_for;

// The robot stands when its ground truth and its estimate stay put for a while.
bool wait_until_still(Daemon& d, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  api::Pose last = d.state_bus().state().value.pose;
  while (std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(400ms);
    const api::Pose now = d.state_bus().state().value.pose;
    if (std::hypot(now.x - last.x, now.y - last.y) < 1e-6 && std::abs(now.yaw - last.yaw) < 1e-6) return true;
    last = now;
  }
  return false;
}

Eigen::Isometry3d planar(double x, double y, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  return T;
}
Eigen::Isometry3d planar(const json& p) {
  return planar(p["x"].get<double>(), p["y"].get<double>(), p["yaw"].get<double>());
}
double yaw_of(const Eigen::Isometry3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }

std::map<std::uint64_t, json> by_seq(const json& trajectory) {
  std::map<std::uint64_t, json> out;
  for (const auto& p : trajectory["points"]) out[p["seq"].get<std::uint64_t>()] = p;
  return out;
}

std::uint64_t metric(const std::string& text, const std::string& line_start) {
  const auto at = text.find("\n" + line_start + " ");
  if (at == std::string::npos) return UINT64_MAX;
  return std::stoull(text.substr(at + line_start.size() + 2));
}

// What `shown` (a pose published before any correction) is after `C`, a correction in the
// pipeline's frame: T_world_pipeline C T_world_pipeline^-1 shown.
Eigen::Isometry3d corrected(const Eigen::Isometry3d& T_world_pipeline, const Eigen::Isometry3d& C,
                            const Eigen::Isometry3d& shown) {
  return T_world_pipeline * C * T_world_pipeline.inverse() * shown;
}

// A loop from the run's last stamp back to its first: the live pose (and the poses after each
// listed keyframe's stamp) corrected by T_world_odom (and by that keyframe's correction).
slam::LoopCorrection loop_back(const std::vector<api::Time>& stamps, const Eigen::Isometry3d& T_world_odom,
                               std::vector<std::pair<api::Time, Eigen::Isometry3d>> keyframes, int inliers) {
  slam::LoopCorrection loop;
  loop.kind = slam::LoopCorrection::Kind::kLoop;
  loop.t = stamps.back();
  loop.match_t = stamps.front();
  loop.inliers = inliers;
  loop.T_world_odom = T_world_odom;
  loop.keyframes = std::move(keyframes);
  return loop;
}

void expect_pose(const json& point, const Eigen::Isometry3d& want, const std::string& what) {
  EXPECT_NEAR(point["x"].get<double>(), want.translation().x(), 1e-4) << what;
  EXPECT_NEAR(point["y"].get<double>(), want.translation().y(), 1e-4) << what;
  EXPECT_NEAR(std::remainder(point["yaw"].get<double>() - yaw_of(want), 2 * M_PI), 0.0, 1e-4) << what;
}

TEST(DaemonLoopTest, ALoopCorrectionReachesTheWebSocketAndTheServedTrajectoryFollows) {
  Config c;
  c.nav_enabled = false;  // no camera frames needed: the wheel odometry alone
  c.source.render = false;
  const std::string tum = ::testing::TempDir() + "/robotd_daemon_loop_test.tum";
  std::filesystem::remove(tum);
  c.trajectory_path = tum;
  LoopInjector injector;
  Daemon d(c, quiet_logger(), injector.seams());
  const Eigen::Isometry3d anchor = slam::geometry::to_isometry(*d.ground_truth());  // the start pose
  ASSERT_EQ(d.start(), "");

  server::http::HandlerOptions ho;
  ho.token = "secret";
  ho.extra_metrics = [&d] { return d.metrics_text(); };
  server::http::ApiHandlers handlers(ho, d.state_bus(), d.arbiter());
  server::http::ServerOptions so;
  so.host = "127.0.0.1";
  so.port = 0;
  so.threads = 2;  // as robotd runs it
  server::http::Server http(so, handlers);
  std::thread http_thread([&http] { http.run(); });
  const std::uint16_t port = http.port();
  WsClient ws(port);
  ws.send({{"type", "subscribe"}, {"channels", {"events"}}});
  ws.read_type("subscribed");

  // A curve, then standing still (the deadman stops the wheels), so that the pose is fixed
  // while the correction comes.
  drive_for(d, 0.3, 0.5, 2500ms);
  ASSERT_TRUE(wait_until_still(d, 10s));
  const json before = http_get(port, "/api/v1/trajectory?kind=estimated");
  ASSERT_GE(before["points"].size(), 20u);
  EXPECT_EQ(before["revision"], 0);
  const api::Pose pose_before = d.state_bus().state().value.pose;
  const Eigen::Isometry3d T_world_pipeline = anchor * injector.first_pose().inverse();

  // The loop: poses up to the middle of the run move by C1, the later ones (and the live pose)
  // by C2, as a pose graph spreads a correction along the run.
  const std::vector<api::Time> stamps = injector.stamps();
  ASSERT_GT(stamps.size(), 100u);
  const api::Time t_mid = stamps[stamps.size() / 2];
  const Eigen::Isometry3d C1 = planar(0.2, -0.1, 0.0);
  const Eigen::Isometry3d C2 = planar(0.5, 0.3, 0.15);
  const slam::LoopCorrection loop = loop_back(stamps, C2, {{stamps.front(), C1}, {t_mid, C2}}, 77);
  injector.inject(loop);

  const json ev = ws.read_type("loop");
  EXPECT_EQ(ev["kind"], "loop");
  EXPECT_EQ(ev["inliers"], 77);
  EXPECT_EQ(ev["cue"], "orb");
  EXPECT_NEAR(ev["t"].get<double>(), loop.t.seconds(), 1e-6);
  EXPECT_NEAR(ev["match_t"].get<double>(), loop.match_t.seconds(), 1e-6);
  ASSERT_GE(ev["trajectory_revision"].get<std::uint64_t>(), 1u);

  // The served trajectory, re-read on the event: corrected, the same seqs, the event's revision.
  const json after = http_get(port, "/api/v1/trajectory?kind=estimated");
  EXPECT_EQ(after["revision"], ev["trajectory_revision"]);
  const auto old_points = by_seq(before);
  const auto new_points = by_seq(after);
  int compared = 0, moved_by_c1 = 0, moved_by_c2 = 0;
  for (const auto& [seq, p] : old_points) {
    ASSERT_TRUE(new_points.count(seq)) << "seq " << seq << " is gone";
    const json& q = new_points.at(seq);
    EXPECT_DOUBLE_EQ(q["t"].get<double>(), p["t"].get<double>());
    const bool late = api::Time::from_seconds(p["t"].get<double>()) >= t_mid;
    expect_pose(q, corrected(T_world_pipeline, late ? C2 : C1, planar(p)), "seq " + std::to_string(seq));
    ++(late ? moved_by_c2 : moved_by_c1);
    ++compared;
  }
  EXPECT_GT(moved_by_c1, 5);
  EXPECT_GT(moved_by_c2, 5);

  // The live pose jumped by the correction and nothing more; the event says by how much; the
  // points published since continue from it.
  const Eigen::Isometry3d want_live =
      corrected(T_world_pipeline, C2, planar(pose_before.x, pose_before.y, pose_before.yaw));
  const api::Pose pose_after = d.state_bus().state().value.pose;
  EXPECT_NEAR(pose_after.x, want_live.translation().x(), 1e-3);
  EXPECT_NEAR(pose_after.y, want_live.translation().y(), 1e-3);
  EXPECT_NEAR(std::remainder(pose_after.yaw - yaw_of(want_live), 2 * M_PI), 0.0, 1e-3);
  EXPECT_NEAR(ev["shift_m"].get<double>(), std::hypot(want_live.translation().x() - pose_before.x,
                                                      want_live.translation().y() - pose_before.y), 1e-3);
  EXPECT_NEAR(ev["yaw_change_rad"].get<double>(), 0.15, 1e-3);
  std::this_thread::sleep_for(500ms);
  const json latest = http_get(port, "/api/v1/trajectory?kind=estimated");
  expect_pose(latest["points"].back(), want_live, "the newest point");

  // Counted, by kind.
  const std::string metrics = http_body(port, "/api/v1/metrics");
  EXPECT_EQ(metric(metrics, "robotd_slam_loop_corrections_total{kind=\"loop\"}"), 1u) << metrics;
  EXPECT_EQ(metric(metrics, "robotd_slam_loop_corrections_total{kind=\"relocalization\"}"), 0u);
  EXPECT_EQ(metric(metrics, "robotd_trajectory_revision"), ev["trajectory_revision"].get<std::uint64_t>());

  // A relocalization re-anchors the whole run with one correction: every point, including those
  // already corrected once, is the pipeline's own pose under it (not the first correction's
  // result moved again).
  const Eigen::Isometry3d C3 = planar(-0.4, 0.2, -0.3);
  slam::LoopCorrection reloc;
  reloc.kind = slam::LoopCorrection::Kind::kRelocalization;
  reloc.t = injector.stamps().back();
  reloc.match_t = stamps.front();
  reloc.inliers = 55;
  reloc.T_world_odom = C3;
  reloc.keyframes = {{stamps.front(), C3}};
  injector.inject(reloc);
  const json ev2 = ws.read_type("loop");
  EXPECT_EQ(ev2["kind"], "relocalization");
  EXPECT_GT(ev2["trajectory_revision"].get<std::uint64_t>(), ev["trajectory_revision"].get<std::uint64_t>());
  const auto reloc_points = by_seq(http_get(port, "/api/v1/trajectory?kind=estimated"));
  for (const auto& [seq, p] : old_points)
    expect_pose(reloc_points.at(seq), corrected(T_world_pipeline, C3, planar(p)), "relocalized seq " + std::to_string(seq));
  EXPECT_EQ(metric(http_body(port, "/api/v1/metrics"),
                   "robotd_slam_loop_corrections_total{kind=\"relocalization\"}"),
            1u);

  // A pipeline restart (POST /slam/reset) begins a new run: a correction of the new run
  // re-expresses its own points only, the old run's stay as they were.
  const auto settled = by_seq(http_get(port, "/api/v1/trajectory?kind=estimated"));
  const std::uint64_t last_old_seq = settled.rbegin()->first;
  d.reset_slam();
  for (int i = 0; i < 100 && d.state_bus().versions().trajectory < last_old_seq + 10; ++i)
    std::this_thread::sleep_for(100ms);
  ASSERT_GE(d.state_bus().versions().trajectory, last_old_seq + 10);
  std::this_thread::sleep_for(300ms);  // the points just appended were published by the new run
  const auto before_new_loop = by_seq(http_get(port, "/api/v1/trajectory?kind=estimated"));
  const std::vector<api::Time> stamps2 = injector.stamps();
  slam::LoopCorrection again = loop_back(stamps2, planar(1.0, 0.0, 0.0), {{stamps2.front(), planar(1.0, 0.0, 0.0)}}, 33);
  again.cue = slam::LoopCorrection::Cue::kDepth;  // a depth-geometry loop: the dashboard is told the cue
  injector.inject(again);
  const json ev_again = ws.read_type("loop");
  EXPECT_EQ(ev_again["inliers"], 33);
  EXPECT_EQ(ev_again["cue"], "depth");
  const auto after_new_loop = by_seq(http_get(port, "/api/v1/trajectory?kind=estimated"));
  for (const auto& [seq, p] : settled) {
    EXPECT_DOUBLE_EQ(after_new_loop.at(seq)["x"].get<double>(), p["x"].get<double>()) << "old run, seq " << seq;
    EXPECT_DOUBLE_EQ(after_new_loop.at(seq)["y"].get<double>(), p["y"].get<double>()) << "old run, seq " << seq;
  }
  int new_run_moved = 0;
  for (const auto& [seq, p] : before_new_loop) {
    if (seq <= last_old_seq + 3) continue;  // the hand-over between the runs
    const json& q = after_new_loop.at(seq);
    EXPECT_NEAR(std::hypot(q["x"].get<double>() - p["x"].get<double>(), q["y"].get<double>() - p["y"].get<double>()),
                1.0, 1e-4) << "new run, seq " << seq;
    ++new_run_moved;
  }
  EXPECT_GT(new_run_moved, 3);

  http.stop();
  http_thread.join();
  d.stop();

  // output.trajectory_path holds the corrected trajectory.
  std::ifstream in(tum);
  std::string line;
  while (std::getline(in, line) && (line.empty() || line[0] == '#')) {
  }
  std::istringstream first(line);
  double t = 0, x = 0, y = 0;
  ASSERT_TRUE(first >> t >> x >> y) << line;
  const json& p0 = old_points.begin()->second;
  ASSERT_NEAR(t, p0["t"].get<double>(), 1e-6) << "the first written pose is the first served point";
  const Eigen::Isometry3d want0 = corrected(T_world_pipeline, C3, planar(p0));
  EXPECT_NEAR(x, want0.translation().x(), 1e-4);
  EXPECT_NEAR(y, want0.translation().y(), 1e-4);
  EXPECT_GT(compared, 0);
}

}  // namespace

namespace {

// OMFF on the rendered simulator camera, without navigation, writing its map to `save_map`.
Config omff_map_config(const std::string& save_map) {
  Config c;
  c.pipeline = server::daemon::Pipeline::kOmff;
  c.source.render = true;  // OMFF needs camera frames
  c.nav_enabled = false;
  c.slam.save_map = save_map;
  return c;
}

void wait_until_tracking(Daemon& d) {
  for (int i = 0; i < 200 && d.state_bus().state().value.tracking != api::TrackingState::kTracking; ++i)
    std::this_thread::sleep_for(100ms);
}

std::string config_error(const Config& c) {
  try {
    Daemon d(c, quiet_logger());
  } catch (const server::daemon::ConfigError& e) {
    return e.what();
  }
  return "";
}

// slam.save_map writes the visual pipeline's map when the daemon stops (not an empty one over it),
// and slam.load_map takes it at the next start; a file that is not a map, or a save_map folder that does not exist, stops
// the daemon before it starts, naming the key.
// The occupied cells' centres (world xy) of a published map payload (GET /map's JSON).
std::vector<Eigen::Vector2d> occupied_cells(const std::shared_ptr<const std::string>& payload) {
  const json m = json::parse(*payload);
  const json& g = m["grid"];
  const std::string b64 = g["cells"].get<std::string>();
  std::vector<std::int8_t> cells;
  std::uint32_t acc = 0;
  int bits = 0;
  for (const char ch : b64) {
    int v = -1;
    if (ch >= 'A' && ch <= 'Z') v = ch - 'A';
    else if (ch >= 'a' && ch <= 'z') v = ch - 'a' + 26;
    else if (ch >= '0' && ch <= '9') v = ch - '0' + 52;
    else if (ch == '+') v = 62;
    else if (ch == '/') v = 63;
    if (v < 0) continue;  // '=' padding
    acc = (acc << 6) | static_cast<std::uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      cells.push_back(static_cast<std::int8_t>((acc >> bits) & 0xFF));
    }
  }
  const int w = g["width"].get<int>(), h = g["height"].get<int>();
  const double res = g["resolution_m"].get<double>();
  const Eigen::Vector2d origin(g["origin_x_m"].get<double>(), g["origin_y_m"].get<double>());
  EXPECT_EQ(cells.size(), static_cast<std::size_t>(w) * h);
  std::vector<Eigen::Vector2d> out;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (cells[static_cast<std::size_t>(y) * w + x] > 50) out.push_back(origin + res * Eigen::Vector2d(x + 0.5, y + 0.5));
    }
  }
  return out;
}

// A loop correction moves the navigator's grid with the world: the robot stands seeing the
// room, the correction moves the world 0.4 m / 0.4 m and 0.1 rad at the robot, and the next
// published map has the walls where the correction took them, not where they were (without the
// grid's move the old cells stay occupied for seconds beside the newly seen ones).
TEST(DaemonLoopTest, ALoopCorrectionMovesTheNavigatorsGridWithTheWorld) {
  Config c;  // the simulator rendering, navigation on
  LoopInjector injector;
  Daemon d(c, quiet_logger(), injector.seams());
  const Eigen::Isometry3d anchor = slam::geometry::to_isometry(*d.ground_truth());
  ASSERT_EQ(d.start(), "");
  // The room mapped while the robot turns on the spot, then stands.
  std::this_thread::sleep_for(1500ms);
  drive_for(d, 0.0, 0.6, 3000ms);
  ASSERT_TRUE(wait_until_still(d, 10s));
  std::vector<Eigen::Vector2d> before;
  std::uint64_t version = 0;
  for (int i = 0; i < 100 && before.size() < 50; ++i) {
    std::this_thread::sleep_for(100ms);
    const auto m = d.state_bus().map();
    if (m.payload) {
      before = occupied_cells(m.payload);
      version = m.version;
    }
  }
  ASSERT_GE(before.size(), 50u) << "the room was not mapped";
  const std::vector<api::Time> stamps = injector.stamps();
  ASSERT_FALSE(stamps.empty());
  const Eigen::Isometry3d T_world_pipeline = anchor * injector.first_pose().inverse();
  const Eigen::Isometry3d C = planar(0.4, 0.4, 0.1);
  injector.inject(loop_back(stamps, C, {{stamps.front(), C}}, 50));
  // The world's motion (the robot had no correction before): T_world_pipeline C T_world_pipeline^-1.
  const Eigen::Isometry3d M3 = T_world_pipeline * C * T_world_pipeline.inverse();
  Eigen::Isometry2d M = Eigen::Isometry2d::Identity();
  M.linear() = Eigen::Rotation2Dd(yaw_of(M3)).toRotationMatrix();
  M.translation() = M3.translation().head<2>();
  // The first map published after the correction reached the navigator (within 1 s of it).
  std::this_thread::sleep_for(300ms);
  std::vector<Eigen::Vector2d> after;
  for (int i = 0; i < 50; ++i) {
    const auto m = d.state_bus().map();
    if (m.version > version) {
      after = occupied_cells(m.payload);
      break;
    }
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_FALSE(after.empty()) << "no map published after the correction";
  const auto occupied_near = [&](const Eigen::Vector2d& xy) {
    for (const auto& q : after) {
      if ((q - xy).norm() < 0.06) return true;
    }
    return false;
  };
  int stayed = 0, moved = 0;
  for (const auto& p : before) {
    stayed += occupied_near(p) ? 1 : 0;
    moved += occupied_near(M * p) ? 1 : 0;
  }
  const double n = static_cast<double>(before.size());
  std::printf("grid after the correction: %zu occupied cells before, %.0f%% where the correction took them, %.0f%% "
              "still where they were\n",
              before.size(), 100.0 * moved / n, 100.0 * stayed / n);
  EXPECT_GT(moved / n, 0.6);
  EXPECT_LT(stayed / n, 0.3);
  d.stop();
}

TEST(DaemonMapTest, TheMapIsSavedOnStopAndLoadsAtTheNextStart) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(::testing::TempDir()) / ("robotd_map_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const Config c = omff_map_config((dir / "run1.map").string());
  {
    Daemon d(c, quiet_logger());
    ASSERT_EQ(d.start(), "");
    wait_until_tracking(d);
    drive_for(d, 0.2, 0.3, 1500ms);  // a few keyframes (OMFF makes them as the camera moves)
    d.stop();
  }
  ASSERT_TRUE(fs::exists(c.slam.save_map));
  EXPECT_GT(fs::file_size(c.slam.save_map), 0u);
  const std::uintmax_t saved_bytes = fs::file_size(c.slam.save_map);

  // A run that made no keyframe but its first (standing still, so OMFF makes no more) does not
  // replace the map with a near-empty one on stop.
  {
    Daemon d(c, quiet_logger());
    ASSERT_EQ(d.start(), "");
    std::this_thread::sleep_for(500ms);
    d.stop();
  }
  EXPECT_EQ(fs::file_size(c.slam.save_map), saved_bytes);

  Config next = c;
  next.slam.load_map = c.slam.save_map;
  next.slam.save_map.clear();
  EXPECT_EQ(config_error(next), "");

  {
    std::ofstream bad(dir / "bad.map", std::ios::binary);
    bad << "not a map at all";
  }
  next.slam.load_map = (dir / "bad.map").string();
  const std::string why = config_error(next);
  EXPECT_EQ(why.rfind("slam.load_map: ", 0), 0u) << why;
  EXPECT_NE(why.find("bad.map"), std::string::npos) << why;

  next.slam.load_map.clear();
  next.slam.save_map = (dir / "no_such_folder" / "x.map").string();
  EXPECT_NE(config_error(next).find("slam.save_map: the folder"), std::string::npos) << config_error(next);
  fs::remove_all(dir);
}

}  // namespace

namespace {

using server::daemon::testing::ScriptedPipelines;

struct HttpReply {
  int status = 0;
  json body;
};

HttpReply http_post(std::uint16_t port, const std::string& target, const std::string& body = "",
                    const std::string& token = "secret") {
  net::io_context ioc;
  tcp::socket socket(ioc);
  socket.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
  bhttp::request<bhttp::string_body> req{bhttp::verb::post, target, 11};
  req.set(bhttp::field::host, "127.0.0.1");
  if (!token.empty()) req.set(bhttp::field::authorization, "Bearer " + token);
  if (!body.empty()) req.set(bhttp::field::content_type, "application/json");
  req.body() = body;
  req.prepare_payload();
  bhttp::write(socket, req);
  beast::flat_buffer buffer;
  bhttp::response<bhttp::string_body> res;
  bhttp::read(socket, buffer, res);
  return {static_cast<int>(res.result_int()), json::parse(res.body())};
}

// The REST server robotd runs, on loopback: the daemon's commands wired as robotd_main does.
struct Api {
  explicit Api(Daemon& d) : handlers(options(d), d.state_bus(), d.arbiter()), http(server_options(), handlers) {
    thread = std::thread([this] { http.run(); });
  }
  ~Api() {
    http.stop();
    thread.join();
  }
  static server::http::HandlerOptions options(Daemon& d) {
    server::http::HandlerOptions ho;
    ho.token = "secret";
    ho.extra_metrics = [&d] { return d.metrics_text(); };
    ho.slam_reset = d.slam_reset_callback();
    ho.slam_save_map = [&d] { return d.save_map(); };
    return ho;
  }
  static server::http::ServerOptions server_options() {
    server::http::ServerOptions so;
    so.host = "127.0.0.1";
    so.port = 0;
    so.threads = 2;  // as robotd: a save does not hold the other requests up
    return so;
  }
  std::uint16_t port() { return http.port(); }
  server::http::ApiHandlers handlers;
  server::http::Server http;
  std::thread thread;
};

std::string message_of(const HttpReply& r) { return r.body.at("error").at("message").get<std::string>(); }

class DaemonMapSave : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(::testing::TempDir()) / ("robotd_map_save_test_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

// POST /slam/map/save refuses clearly, and writes nothing, when there is nothing to save or
// nowhere configured; a body naming a path is refused (the map only goes to slam.save_map); a
// failure to write is a 500 naming the cause. The pipeline is scripted (no camera needed).
TEST_F(DaemonMapSave, RefusalsAreClearAndOnlyTheConfiguredPathIsWritten) {
  Config c;
  c.pipeline = server::daemon::Pipeline::kOmff;
  c.source.render = false;
  c.nav_enabled = false;
  c.slam.save_map = (dir_ / "live.map").string();
  ScriptedPipelines pipelines;
  Daemon d(c, quiet_logger(), pipelines.seams());
  ASSERT_EQ(d.start(), "");
  Api api(d);

  EXPECT_EQ(http_post(api.port(), "/api/v1/slam/map/save", "", "").status, 401);
  HttpReply r = http_post(api.port(), "/api/v1/slam/map/save");  // no loop-closure counters at all
  EXPECT_EQ(r.status, 409);
  EXPECT_NE(message_of(r).find("keeps no loop-closure map"), std::string::npos) << r.body;
  pipelines.set_counters({{"loop_map_keyframes", 0.0}});
  r = http_post(api.port(), "/api/v1/slam/map/save");
  EXPECT_EQ(r.status, 409);
  EXPECT_EQ(r.body["error"]["code"], "conflict");
  EXPECT_NE(message_of(r).find("no keyframes yet"), std::string::npos) << r.body;
  EXPECT_TRUE(pipelines.saved_paths().empty());

  pipelines.set_counters({{"loop_map_keyframes", 7.0}, {"map_saved_keyframes", 7.0}});
  const std::string elsewhere = (dir_ / "elsewhere.map").string();
  r = http_post(api.port(), "/api/v1/slam/map/save", json{{"path", elsewhere}}.dump());
  EXPECT_EQ(r.status, 400);
  EXPECT_FALSE(std::filesystem::exists(elsewhere));
  EXPECT_TRUE(pipelines.saved_paths().empty());

  r = http_post(api.port(), "/api/v1/slam/map/save");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.body["path"], c.slam.save_map);
  EXPECT_EQ(r.body["keyframes"], 7);
  EXPECT_EQ(r.body["bytes"], std::string(ScriptedPipelines::contents).size());
  EXPECT_GE(r.body["milliseconds"].get<double>(), 0.0);
  EXPECT_EQ(pipelines.saved_paths(), std::vector<std::string>{c.slam.save_map});

  pipelines.set_save_error("disk full");
  r = http_post(api.port(), "/api/v1/slam/map/save");
  EXPECT_EQ(r.status, 500);
  EXPECT_NE(message_of(r).find("disk full"), std::string::npos) << r.body;
  d.stop();

  // Nowhere configured, or no loop closure: nothing is asked of the pipeline.
  for (const bool loop : {true, false}) {
    Config other = c;
    other.slam.save_map.clear();
    other.slam.loop = loop;
    ScriptedPipelines p2;
    p2.set_counters({{"loop_map_keyframes", 7.0}});
    Daemon d2(other, quiet_logger(), p2.seams());
    ASSERT_EQ(d2.start(), "");
    const auto result = d2.save_map();
    ASSERT_TRUE(std::holds_alternative<api::ApiError>(result));
    const auto& e = std::get<api::ApiError>(result);
    EXPECT_EQ(e.code, api::ErrorCode::kConflict);
    EXPECT_NE(e.message.find(loop ? "no slam.save_map path" : "loop closure is off"), std::string::npos) << e.message;
    EXPECT_TRUE(p2.saved_paths().empty());
    d2.stop();
  }
  Config odometry;
  odometry.nav_enabled = false;
  odometry.source.render = false;
  odometry.slam.save_map = c.slam.save_map;
  Daemon d3(odometry, quiet_logger());
  const auto result = d3.save_map();
  ASSERT_TRUE(std::holds_alternative<api::ApiError>(result));
  EXPECT_NE(std::get<api::ApiError>(result).message.find("loop closure is off"), std::string::npos);
}

// The real OMFF pipeline on the simulator: POST /slam/map/save while it runs answers with the
// file (its size as on disk), the pipeline goes on estimating, a later save has at least as
// many keyframes, and the saved map is one robotd loads (slam.load_map) at the next start.
TEST_F(DaemonMapSave, AMapSavedWhileRunningLoadsAndTheRunGoesOn) {
  const Config c = omff_map_config((dir_ / "live.map").string());
  Daemon d(c, quiet_logger());
  ASSERT_EQ(d.start(), "");
  Api api(d);
  wait_until_tracking(d);
  ASSERT_EQ(d.state_bus().state().value.tracking, api::TrackingState::kTracking);
  drive_for(d, 0.2, 0.3, 1500ms);  // a few keyframes

  HttpReply first;
  for (int i = 0; i < 300; ++i) {  // until the loop closer has its first keyframe (a bound, 30 s)
    first = http_post(api.port(), "/api/v1/slam/map/save");
    if (first.status != 409) break;
    EXPECT_NE(message_of(first).find("no keyframes yet"), std::string::npos) << first.body;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_EQ(first.status, 200) << first.body;
  EXPECT_EQ(first.body["path"], c.slam.save_map);
  EXPECT_GE(first.body["keyframes"].get<int>(), 1);
  EXPECT_EQ(first.body["bytes"].get<std::uintmax_t>(), std::filesystem::file_size(c.slam.save_map));
  EXPECT_GT(first.body["milliseconds"].get<double>(), 0.0);
  EXPECT_FALSE(std::filesystem::exists(c.slam.save_map + ".tmp"));
  const std::filesystem::path copy = dir_ / "first.map";
  std::filesystem::copy_file(c.slam.save_map, copy);

  // The run goes on.
  const std::uint64_t estimates = metric(http_body(api.port(), "/api/v1/metrics"), "robotd_slam_estimates_total");
  drive_for(d, 0.2, -0.3, 1500ms);
  EXPECT_GT(metric(http_body(api.port(), "/api/v1/metrics"), "robotd_slam_estimates_total"), estimates);
  EXPECT_EQ(d.state_bus().state().value.tracking, api::TrackingState::kTracking);
  const HttpReply second = http_post(api.port(), "/api/v1/slam/map/save");
  ASSERT_EQ(second.status, 200) << second.body;
  EXPECT_GE(second.body["keyframes"].get<int>(), first.body["keyframes"].get<int>());
  d.stop();

  // The map saved while running loads at the next start (the pipeline is built with it).
  Config next = c;
  next.slam.load_map = copy.string();
  next.slam.save_map.clear();
  EXPECT_EQ(config_error(next), "");
}

}  // namespace
