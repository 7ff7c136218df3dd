// server::http::Server on loopback (port 0) with a real Beast client: HTTP, keep-alive, 413,
// WebSocket subscribe/teleop/auth, a stalled client, Origin check, static files.
#include "server/http/server.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <unistd.h>
#include <vector>

#include "api/messages_json.hpp"

namespace server::http {
namespace {

namespace beast = boost::beast;
namespace bhttp = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;

template <typename Pred>
bool eventually(Pred pred, std::chrono::seconds limit = 20s) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return pred();
}

struct Loopback {
  explicit Loopback(ServerOptions so = {}, double state_hz = 30.0)
      : arbiter({}, [this](const ArbiterDecision& d) {
          std::lock_guard lock(mutex);
          decisions.push_back(d);
        },
                [] { return api::Time::from_ns(0); }),
        handlers(make_options(), bus, arbiter) {
    so.host = "127.0.0.1";
    so.port = 0;
    so.ws_state_rate_hz = state_hz;
    server = std::make_unique<Server>(so, handlers);
    thread = std::thread([this] { server->run(); });
  }
  ~Loopback() {
    server->stop();
    thread.join();
    server.reset();
  }
  static HandlerOptions make_options() {
    HandlerOptions o;
    o.token = "secret";
    return o;
  }
  std::size_t decision_count() {
    std::lock_guard lock(mutex);
    return decisions.size();
  }
  std::uint16_t port() const { return server->port(); }

  std::mutex mutex;
  std::vector<ArbiterDecision> decisions;
  StateBus bus;
  CommandArbiter arbiter;
  ApiHandlers handlers;
  std::unique_ptr<Server> server;
  std::thread thread;
};

struct Client {
  explicit Client(std::uint16_t port) : socket(ioc) {
    socket.connect(tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
  }
  bhttp::response<bhttp::string_body> request(bhttp::verb verb, const std::string& target,
                                               const std::string& body = "",
                                               const std::string& token = "") {
    bhttp::request<bhttp::string_body> req{verb, target, 11};
    req.set(bhttp::field::host, "127.0.0.1");
    if (!token.empty()) req.set(bhttp::field::authorization, "Bearer " + token);
    req.keep_alive(true);
    req.body() = body;
    req.prepare_payload();
    bhttp::write(socket, req);
    bhttp::response<bhttp::string_body> res;
    bhttp::read(socket, buffer, res);
    return res;
  }
  net::io_context ioc;
  tcp::socket socket;
  beast::flat_buffer buffer;
};

struct WsClient {
  WsClient(std::uint16_t port, const std::string& origin = "") : ws(ioc) {
    net::connect(ws.next_layer(),
                 std::vector<tcp::endpoint>{tcp::endpoint(net::ip::make_address("127.0.0.1"), port)});
    if (!origin.empty())
      ws.set_option(websocket::stream_base::decorator(
          [origin](websocket::request_type& r) { r.set(bhttp::field::origin, origin); }));
    ws.handshake("127.0.0.1:" + std::to_string(port), "/api/v1/stream");
  }
  void send(const json& j) { ws.write(net::buffer(j.dump())); }
  json read() {
    beast::flat_buffer b;
    ws.read(b);
    return json::parse(beast::buffers_to_string(b.data()));
  }
  /// Reads until a message of `type` (skipping others).
  json read_type(const std::string& type) {
    for (;;) {
      json j = read();
      if (j.value("type", "") == type) return j;
    }
  }
  net::io_context ioc;
  websocket::stream<tcp::socket> ws;
};

std::uint64_t metric(ApiHandlers& h, const std::string& name) {
  Request r;
  r.method = "GET";
  r.target = "/api/v1/metrics";
  const std::string text = h.handle(r).body;
  const auto pos = text.find("\n" + name + " ");
  if (pos == std::string::npos) return 0;
  return std::stoull(text.substr(pos + name.size() + 2));
}

TEST(ServerLoopback, GetStateOverHttp) {
  Loopback lb;
  api::RobotState s;
  s.pose.x = 4.25;
  lb.bus.publish_state(s);
  Client c(lb.port());
  auto res = c.request(bhttp::verb::get, "/api/v1/state");
  ASSERT_EQ(res.result_int(), 200u);
  EXPECT_EQ(res[bhttp::field::content_type], "application/json");
  EXPECT_DOUBLE_EQ(api::robot_state_from_json(json::parse(res.body())).pose.x, 4.25);
}

TEST(ServerLoopback, KeepAliveServesTwoRequestsOnOneConnection) {
  Loopback lb;
  Client c(lb.port());
  EXPECT_EQ(c.request(bhttp::verb::get, "/api/v1/health").result_int(), 200u);
  auto res = c.request(bhttp::verb::get, "/api/v1/nope");
  EXPECT_EQ(res.result_int(), 404u);
  EXPECT_EQ(json::parse(res.body())["error"]["code"], "not_found");
}

TEST(ServerLoopback, OversizedBodyIs413AndDoesNotMove) {
  Loopback lb;
  Client c(lb.port());
  auto res = c.request(bhttp::verb::post, "/api/v1/teleop", std::string(20 * 1024, ' '), "secret");
  EXPECT_EQ(res.result_int(), 413u);
  EXPECT_EQ(json::parse(res.body())["error"]["code"], "payload_too_large");
  EXPECT_EQ(lb.decision_count(), 0u);
  EXPECT_NE(lb.handlers.handle({"GET", "/api/v1/metrics", {}, ""})
                .body.find(R"(robotd_http_requests_total{route="/api/v1/teleop",status="413"} 1)"),
            std::string::npos);
}

TEST(ServerLoopback, TeleopOverHttpWithTokenReachesTheSink) {
  Loopback lb;
  Client c(lb.port());
  EXPECT_EQ(c.request(bhttp::verb::post, "/api/v1/teleop", R"({"linear_mps":0.2,"angular_radps":0})").result_int(), 401u);
  EXPECT_EQ(c.request(bhttp::verb::post, "/api/v1/teleop", R"({"linear_mps":0.2,"angular_radps":0})", "secret").result_int(), 200u);
  EXPECT_EQ(lb.decision_count(), 1u);
}

TEST(ServerLoopback, WebSocketSubscriberReceivesStateFrames) {
  Loopback lb;
  WsClient ws(lb.port());
  ws.send({{"type", "subscribe"}, {"channels", {"state", "trajectory"}}});
  EXPECT_EQ(ws.read_type("subscribed")["type"], "subscribed");
  EXPECT_TRUE(eventually([&] { return lb.handlers.ws_clients() == 1; }));
  api::RobotState s;
  s.pose.y = -2.5;
  lb.bus.publish_state(s);
  json f = ws.read_type("state");
  EXPECT_DOUBLE_EQ(api::robot_state_from_json(f["data"]).pose.y, -2.5);
  lb.bus.append_trajectory(TrajectoryKind::kEstimated, {});
  json t = ws.read_type("trajectory");
  EXPECT_EQ(t["points"].size(), 1u);
  EXPECT_EQ(t["last_seq"], 1);
}

TEST(ServerLoopback, NewStateSubscriberGetsTheLatestStateAtOnce) {
  Loopback lb;
  api::RobotState s;
  s.pose.x = 7.0;
  lb.bus.publish_state(s);
  WsClient ws(lb.port());
  ws.send({{"type", "subscribe"}, {"channels", {"state"}}});
  EXPECT_DOUBLE_EQ(api::robot_state_from_json(ws.read_type("state")["data"]).pose.x, 7.0);
}

TEST(ServerLoopback, MapSubscriberGetsTheCurrentMapThenEachNewOne) {
  Loopback lb;
  lb.bus.publish_map(std::make_shared<const std::string>(R"({"grid":{"width":1}})"));
  WsClient ws(lb.port());
  ws.send({{"type", "subscribe"}, {"channels", {"map"}}});
  json first = ws.read_type("map");
  EXPECT_EQ(first["version"], 1);
  EXPECT_EQ(first["data"]["grid"]["width"], 1);
  lb.bus.publish_map(std::make_shared<const std::string>(R"({"grid":{"width":2}})"));
  // The fan-out may also have sent version 1 (published as the client subscribed): versions
  // only grow, and version 2 follows.
  json second = ws.read_type("map");
  if (second["version"] == 1) second = ws.read_type("map");
  EXPECT_EQ(second["version"], 2);
  EXPECT_EQ(second["data"]["grid"]["width"], 2);
}

TEST(ServerLoopback, SlipStartAndEndAreEvents) {
  Loopback lb;
  WsClient ws(lb.port());
  ws.send({{"type", "subscribe"}, {"channels", {"events"}}});
  ws.read_type("subscribed");
  api::SlipPoint p;
  p.factor = 1.0;
  lb.bus.append_slip(p);  // no change of the flag: no event
  p.factor = 0.1;
  p.slipping = true;
  p.t = api::Time::from_ns(2'000'000'000);
  lb.bus.append_slip(p);
  json start = ws.read_type("slip_event");
  EXPECT_EQ(start["state"], "start");
  EXPECT_DOUBLE_EQ(start["t"].get<double>(), 2.0);
  p.slipping = false;
  p.factor = 0.9;
  lb.bus.append_slip(p);
  EXPECT_EQ(ws.read_type("slip_event")["state"], "end");
}

TEST(ServerLoopback, LoopEventsGoToEventsSubscribersAfterTheRewrite) {
  Loopback lb;
  api::TrajectoryPoint p;
  p.x = 1.0;
  lb.bus.append_trajectory(TrajectoryKind::kEstimated, p);
  WsClient ws(lb.port());
  ws.send({{"type", "subscribe"}, {"channels", {"events", "trajectory"}}});
  ws.read_type("subscribed");
  p.seq = 1;
  p.x = 3.0;
  const std::uint64_t revision = lb.bus.rewrite_trajectory(TrajectoryKind::kEstimated, {p});
  api::LoopEvent e;
  e.kind = api::LoopEvent::Kind::kMapLocalized;
  e.t = api::Time::from_seconds(12.5);
  e.match_t = api::Time::from_seconds(3.0);
  e.inliers = 61;
  e.shift_m = 0.4;
  e.yaw_change_rad = -0.1;
  e.trajectory_revision = revision;
  lb.bus.append_loop_event(e);
  json ev = ws.read_type("loop");
  EXPECT_EQ(ev["kind"], "map_localized");
  EXPECT_EQ(ev["seq"], 1);
  EXPECT_DOUBLE_EQ(ev["t"].get<double>(), 12.5);
  EXPECT_DOUBLE_EQ(ev["match_t"].get<double>(), 3.0);
  EXPECT_EQ(ev["inliers"], 61);
  EXPECT_EQ(ev["cue"], "orb");
  EXPECT_DOUBLE_EQ(ev["shift_m"].get<double>(), 0.4);
  EXPECT_DOUBLE_EQ(ev["yaw_change_rad"].get<double>(), -0.1);
  EXPECT_EQ(ev["trajectory_revision"], revision);
  // Increments after the rewrite carry the new revision.
  p.x = 4.0;
  lb.bus.append_trajectory(TrajectoryKind::kEstimated, p);
  json inc = ws.read_type("trajectory");
  EXPECT_EQ(inc["revision"], revision);
  EXPECT_EQ(inc["points"][0]["seq"], 2);
  // A loop the floor's texture found says so (the dashboard names the cue).
  e.kind = api::LoopEvent::Kind::kLoop;
  e.cue = api::LoopEvent::Cue::kFloor;
  lb.bus.append_loop_event(e);
  ev = ws.read_type("loop");
  EXPECT_EQ(ev["seq"], 2);
  EXPECT_EQ(ev["kind"], "loop");
  EXPECT_EQ(ev["cue"], "floor");
}

TEST(ServerLoopback, GoalOverWebSocketIsAnEvent) {
  Loopback lb;
  WsClient ws(lb.port());
  ws.send({{"type", "auth"}, {"token", "secret"}});
  ws.read_type("auth_ok");
  ws.send({{"type", "subscribe"}, {"channels", {"events"}}});
  ws.read_type("subscribed");
  ws.send({{"type", "goal"}, {"x", 1.0}, {"y", 2.0}, {"yaw", 0.0}});
  json ev = ws.read_type("goal");
  EXPECT_EQ(ev["goal"]["status"], "accepted");
  EXPECT_EQ(ev["goal"]["id"], "g-1");
}

TEST(ServerLoopback, WebSocketTeleopNeedsAuthThenReachesTheSink) {
  Loopback lb;
  {
    WsClient anon(lb.port());
    anon.send({{"type", "teleop"}, {"linear_mps", 0.1}, {"angular_radps", 0.0}});
    EXPECT_EQ(anon.read_type("error")["error"]["code"], "unauthorized");
  }
  EXPECT_EQ(lb.decision_count(), 0u);
  WsClient ws(lb.port());
  ws.send({{"type", "auth"}, {"token", "secret"}});
  EXPECT_EQ(ws.read()["type"], "auth_ok");
  ws.send({{"type", "teleop"}, {"linear_mps", 0.1}, {"angular_radps", 0.0}});
  ASSERT_TRUE(eventually([&] { return lb.decision_count() == 1; }));
  std::lock_guard lock(lb.mutex);
  EXPECT_DOUBLE_EQ(lb.decisions.back().linear_mps, 0.1);
  EXPECT_EQ(lb.decisions.back().source, api::CommandSource::kTeleop);
}

TEST(ServerLoopback, StalledClientDoesNotStopOthersAndItsQueueIsBounded) {
  Loopback lb({}, 1000.0);  // fast fan-out so the stalled socket fills quickly
  WsClient stalled(lb.port());
  stalled.send({{"type", "subscribe"}, {"channels", {"state"}}});
  WsClient live(lb.port());
  live.send({{"type", "subscribe"}, {"channels", {"state"}}});
  live.read_type("subscribed");
  ASSERT_TRUE(eventually([&] { return lb.handlers.ws_clients() == 2; }));

  std::atomic<std::uint64_t> received{0};
  std::atomic<bool> reader_done{false};
  std::thread reader([&] {
    try {
      for (;;) {
        if (live.read().value("type", "") == "state") ++received;
      }
    } catch (const std::exception&) {
    }
    reader_done = true;
  });

  api::RobotState big;  // ~64 KB per frame
  big.drives.push_back({"left", "fault", std::string(64 * 1024, 'x')});
  std::atomic<bool> publishing{true};
  std::thread publisher([&] {
    while (publishing) {
      lb.bus.publish_state(big);
      std::this_thread::sleep_for(1ms);
    }
  });
  const bool dropped = eventually([&] { return metric(lb.handlers, "robotd_ws_dropped_frames_total") > 0; }, 60s);
  const std::uint64_t before = received.load();
  const bool still_flowing = eventually([&] { return received.load() > before + 5; }, 30s);
  publishing = false;
  publisher.join();
  beast::error_code ec;
  live.ws.next_layer().shutdown(tcp::socket::shutdown_both, ec);
  live.ws.next_layer().close(ec);
  reader.join();
  EXPECT_TRUE(dropped);
  EXPECT_TRUE(still_flowing);
  EXPECT_GT(before, 0u);
}

TEST(ServerLoopback, UpgradeWithForeignOriginIsRejected) {
  Loopback lb;
  EXPECT_THROW(WsClient(lb.port(), "http://evil.example"), beast::system_error);
  EXPECT_NO_THROW(WsClient(lb.port(), "http://127.0.0.1:" + std::to_string(lb.port())));
  EXPECT_NO_THROW(WsClient(lb.port(), "http://localhost:" + std::to_string(lb.port())));
}

TEST(ServerLoopback, WebSocketFloodIsClosedAndCounted) {
  Loopback lb;
  WsClient ws(lb.port());
  bool closed = false;
  try {
    for (int i = 0; i < 1000; ++i) ws.send({{"type", "subscribe"}, {"channels", json::array()}});
    for (;;) ws.read();
  } catch (const beast::system_error&) {
    closed = true;
  }
  EXPECT_TRUE(closed);
  EXPECT_TRUE(eventually([&] {
    Request r{"GET", "/api/v1/metrics", {}, ""};
    return lb.handlers.handle(r).body.find(R"(robotd_errors_total{code="too_many_requests"} 1)") !=
           std::string::npos;
  }));
}

TEST(ServerLoopback, StaticFilesWithMimeTypesAndNoDotDot) {
  const auto dir = std::filesystem::temp_directory_path() / ("robotd_http_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir / "js");
  std::ofstream(dir / "index.html") << "<html>hi</html>";
  std::ofstream(dir / "js" / "app.js") << "let x = 1;";
  ServerOptions so;
  so.doc_root = dir.string();
  {
    Loopback lb(so);
    Client c(lb.port());
    auto res = c.request(bhttp::verb::get, "/");
    EXPECT_EQ(res.result_int(), 200u);
    EXPECT_EQ(res.body(), "<html>hi</html>");
    EXPECT_EQ(res[bhttp::field::content_type], "text/html; charset=utf-8");
    res = c.request(bhttp::verb::get, "/js/app.js");
    EXPECT_EQ(res[bhttp::field::content_type], "text/javascript; charset=utf-8");
    EXPECT_EQ(c.request(bhttp::verb::get, "/../etc/passwd").result_int(), 400u);
    EXPECT_EQ(c.request(bhttp::verb::get, "/missing.css").result_int(), 404u);
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace server::http
