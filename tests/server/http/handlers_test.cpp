// ApiHandlers without sockets: every route, every bad-input class, auth, metrics.
#include "server/http/handlers.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <vector>

#include "api/messages_json.hpp"

namespace server::http {
namespace {

using nlohmann::json;

struct Fixture {
  Fixture(HandlerOptions o = make_options())
      : arbiter({}, [this](const ArbiterDecision& d) { decisions.push_back(d); },
                [] { return api::Time::from_ns(0); }),
        handlers(std::move(o), bus, arbiter) {}
  static HandlerOptions make_options() {
    HandlerOptions o;
    o.token = "secret";
    o.version = "1.2.3";
    o.simulation = true;
    o.openapi_path = ROBOT_OPENAPI_PATH;
    return o;
  }
  Response call(std::string method, std::string target, std::string body = "", bool auth = false,
                std::string token = "secret") {
    Request r;
    r.method = std::move(method);
    r.target = std::move(target);
    r.body = std::move(body);
    if (auth) r.headers["authorization"] = "Bearer " + token;
    return handlers.handle(r);
  }
  std::vector<ArbiterDecision> decisions;
  StateBus bus;
  CommandArbiter arbiter;
  ApiHandlers handlers;
};

std::string code_of(const Response& r) { return json::parse(r.body).at("error").at("code"); }

TEST(ApiHandlers, HealthReportsVersionAndSimulation) {
  Fixture f;
  auto r = f.call("GET", "/api/v1/health");
  ASSERT_EQ(r.status, 200);
  auto j = json::parse(r.body);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["version"], "1.2.3");
  EXPECT_EQ(j["simulation"], true);
}

TEST(ApiHandlers, StateIsTheBusState) {
  Fixture f;
  api::RobotState s;
  s.pose.x = 1.5;
  s.estop = true;
  f.bus.publish_state(s);
  auto r = f.call("GET", "/api/v1/state");
  ASSERT_EQ(r.status, 200);
  auto back = api::robot_state_from_json(json::parse(r.body));
  EXPECT_DOUBLE_EQ(back.pose.x, 1.5);
  EXPECT_TRUE(back.estop);
}

TEST(ApiHandlers, TrajectoryIsIncrementalPerKind) {
  Fixture f;
  for (int i = 0; i < 3; ++i) {
    api::TrajectoryPoint p;
    p.x = i;
    f.bus.append_trajectory(TrajectoryKind::kEstimated, p);
  }
  f.bus.append_trajectory(TrajectoryKind::kGroundTruth, {});
  auto j = json::parse(f.call("GET", "/api/v1/trajectory?since=1").body);
  EXPECT_EQ(j["points"].size(), 2u);
  EXPECT_EQ(j["last_seq"], 3);
  EXPECT_EQ(j["kind"], "estimated");
  j = json::parse(f.call("GET", "/api/v1/trajectory?since=0&kind=ground_truth").body);
  EXPECT_EQ(j["points"].size(), 1u);
  EXPECT_EQ(f.call("GET", "/api/v1/trajectory?since=-1").status, 400);
  EXPECT_EQ(f.call("GET", "/api/v1/trajectory?since=abc").status, 400);
  EXPECT_EQ(f.call("GET", "/api/v1/trajectory?kind=bogus").status, 400);
  EXPECT_EQ(f.call("GET", "/api/v1/trajectory?foo=1").status, 400);
}

TEST(ApiHandlers, TrajectoryCarriesItsRevisionAfterARewrite) {
  Fixture f;
  api::TrajectoryPoint p;
  p.x = 1.0;
  f.bus.append_trajectory(TrajectoryKind::kEstimated, p);
  auto j = json::parse(f.call("GET", "/api/v1/trajectory?since=0").body);
  EXPECT_EQ(j["revision"], 0);
  p.seq = 1;
  p.x = 2.5;
  f.bus.rewrite_trajectory(TrajectoryKind::kEstimated, {p});
  j = json::parse(f.call("GET", "/api/v1/trajectory?since=0").body);
  EXPECT_EQ(j["revision"], 1);
  EXPECT_EQ(j["last_seq"], 1);
  EXPECT_DOUBLE_EQ(j["points"][0]["x"].get<double>(), 2.5);
  const std::string metrics = f.call("GET", "/api/v1/metrics").body;
  EXPECT_NE(metrics.find("\nrobotd_trajectory_revision 1\n"), std::string::npos) << metrics;
}

TEST(ApiHandlers, SlipIsIncremental) {
  Fixture f;
  f.bus.append_slip({});
  f.bus.append_slip({});
  auto j = json::parse(f.call("GET", "/api/v1/slip?since=1").body);
  EXPECT_EQ(j["points"].size(), 1u);
  EXPECT_EQ(j["last_seq"], 2);
  EXPECT_EQ(f.call("GET", "/api/v1/slip?kind=estimated").status, 400);
}

TEST(ApiHandlers, MapIs404UntilOneIsPublishedThenItsPayload) {
  Fixture f;
  auto none = f.call("GET", "/api/v1/map");
  EXPECT_EQ(none.status, 404);
  EXPECT_EQ(code_of(none), "not_found");
  f.bus.publish_map(std::make_shared<const std::string>(R"({"version":1,"grid":{"width":3}})"));
  auto r = f.call("GET", "/api/v1/map");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.content_type, "application/json");
  EXPECT_EQ(json::parse(r.body)["grid"]["width"], 3);
  EXPECT_EQ(f.call("POST", "/api/v1/map").status, 405);
}

TEST(ApiHandlers, TeleopWithTokenReachesTheSink) {
  Fixture f;
  auto r = f.call("POST", "/api/v1/teleop", R"({"linear_mps":0.3,"angular_radps":-0.5})", true);
  ASSERT_EQ(r.status, 200) << r.body;
  ASSERT_FALSE(f.decisions.empty());
  EXPECT_DOUBLE_EQ(f.decisions.back().linear_mps, 0.3);
  EXPECT_EQ(f.decisions.back().source, api::CommandSource::kTeleop);
}

TEST(ApiHandlers, CommandsNeedTheToken) {
  Fixture f;
  const std::string body = R"({"linear_mps":0.3,"angular_radps":0})";
  EXPECT_EQ(f.call("POST", "/api/v1/teleop", body).status, 401);
  EXPECT_EQ(f.call("POST", "/api/v1/teleop", body, true, "wrong!").status, 401);
  EXPECT_EQ(f.call("POST", "/api/v1/goals", R"({"x":1,"y":2,"yaw":0})").status, 401);
  EXPECT_EQ(f.call("POST", "/api/v1/estop/release").status, 401);
  EXPECT_EQ(f.call("POST", "/api/v1/slam/reset").status, 401);
  EXPECT_EQ(f.call("DELETE", "/api/v1/goals/g-1").status, 401);
  EXPECT_TRUE(f.decisions.empty());
  EXPECT_EQ(code_of(f.call("POST", "/api/v1/teleop", body)), "unauthorized");
}

TEST(ApiHandlers, EmptyConfiguredTokenRefusesEveryCommand) {
  auto o = Fixture::make_options();
  o.token.clear();
  Fixture f(o);
  EXPECT_EQ(f.call("POST", "/api/v1/teleop", R"({"linear_mps":0,"angular_radps":0})", true, "").status, 401);
}

TEST(ApiHandlers, BadBodiesAre400AndNeverMoveTheRobot) {
  Fixture f;
  for (const char* body : {"", "{", "not json", "[1,2]", R"({"linear_mps":1e400,"angular_radps":0})",
                           R"({"linear_mps":"fast","angular_radps":0})",
                           R"({"linear_mps":50,"angular_radps":0})",
                           R"({"linear_mps":0.1,"angular_radps":0,"boost":1})",
                           R"({"linear_mps":0.1})", R"({"linear_mps":NaN,"angular_radps":0})"}) {
    auto r = f.call("POST", "/api/v1/teleop", body, true);
    EXPECT_EQ(r.status, 400) << body;
    EXPECT_EQ(code_of(r), "bad_request") << body;
  }
  EXPECT_EQ(f.call("POST", "/api/v1/goals", R"({"x":1e5,"y":0,"yaw":0})", true).status, 400);
  EXPECT_EQ(f.call("POST", "/api/v1/goals", R"({"x":1,"y":0})", true).status, 400);
  EXPECT_TRUE(f.decisions.empty());
}

TEST(ApiHandlers, UnknownRouteWrongMethodOversizedBody) {
  Fixture f;
  EXPECT_EQ(f.call("GET", "/api/v1/nope").status, 404);
  EXPECT_EQ(f.call("GET", "/api/v2/state").status, 404);
  EXPECT_EQ(f.call("GET", "/api/v1/goals/g-99").status, 404);
  auto r = f.call("POST", "/api/v1/state");
  EXPECT_EQ(r.status, 405);
  EXPECT_EQ(r.headers["Allow"], "GET");
  r = f.call("GET", "/api/v1/teleop");
  EXPECT_EQ(r.status, 405);
  EXPECT_EQ(r.headers["Allow"], "POST");
  EXPECT_EQ(f.call("PUT", "/api/v1/goals/g-1").headers["Allow"], "GET, DELETE");
  r = f.call("POST", "/api/v1/teleop", std::string(17 * 1024, ' '), true);
  EXPECT_EQ(r.status, 413);
  EXPECT_EQ(code_of(r), "payload_too_large");
}

TEST(ApiHandlers, GoalsLifecycleAndPreemption) {
  Fixture f;
  auto r = f.call("POST", "/api/v1/goals", R"({"x":2,"y":-1,"yaw":1.57})", true);
  ASSERT_EQ(r.status, 202) << r.body;
  auto g1 = api::goal_from_json(json::parse(r.body));
  EXPECT_EQ(g1.status, api::GoalStatus::kAccepted);
  EXPECT_NE(g1.reason.find("no navigator"), std::string::npos);
  auto g2 = api::goal_from_json(json::parse(f.call("POST", "/api/v1/goals", R"({"x":1,"y":1,"yaw":0})", true).body));
  auto back = api::goal_from_json(json::parse(f.call("GET", "/api/v1/goals/" + g1.id).body));
  EXPECT_EQ(back.status, api::GoalStatus::kCanceled);
  EXPECT_NE(back.reason.find(g2.id), std::string::npos);
  r = f.call("DELETE", "/api/v1/goals/" + g2.id, "", true);
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(api::goal_from_json(json::parse(r.body)).status, api::GoalStatus::kCanceled);
  EXPECT_EQ(f.call("DELETE", "/api/v1/goals/" + g2.id, "", true).status, 409);
}

TEST(ApiHandlers, TheNavigatorTakesRefusesAndReportsGoals) {
  std::vector<std::string> started, canceled;
  auto o = Fixture::make_options();
  o.start_goal = [&](const api::Goal& g) -> std::string {
    started.push_back(g.id);
    return g.x > 100.0 ? "goal is outside the map" : "";
  };
  o.cancel_goal = [&](const std::string& id) { canceled.push_back(id); };
  Fixture f(o);
  std::vector<api::Goal> events;
  f.handlers.set_goal_listener([&](const api::Goal& g) { events.push_back(g); });

  auto r = f.call("POST", "/api/v1/goals", R"({"x":2,"y":-1,"yaw":0})", true);
  ASSERT_EQ(r.status, 202) << r.body;
  const auto g1 = api::goal_from_json(json::parse(r.body));
  EXPECT_EQ(g1.reason, "");  // a navigator runs: no "recorded only" note
  ASSERT_EQ(started.size(), 1u);
  EXPECT_EQ(started[0], g1.id);

  // Refused: 409 with the navigator's reason, and the first goal goes on.
  r = f.call("POST", "/api/v1/goals", R"({"x":500,"y":0,"yaw":0})", true);
  EXPECT_EQ(r.status, 409);
  EXPECT_NE(r.body.find("outside the map"), std::string::npos) << r.body;
  EXPECT_EQ(api::goal_from_json(json::parse(f.call("GET", "/api/v1/goals/" + g1.id).body)).status,
            api::GoalStatus::kAccepted);

  // Progress updates the resource; a status change is an event.
  const std::size_t before = events.size();
  f.handlers.update_goal(g1.id, api::GoalStatus::kActive, "", 3.5, 7.0);
  auto back = api::goal_from_json(json::parse(f.call("GET", "/api/v1/goals/" + g1.id).body));
  EXPECT_EQ(back.status, api::GoalStatus::kActive);
  EXPECT_DOUBLE_EQ(back.distance_remaining_m, 3.5);
  EXPECT_DOUBLE_EQ(back.eta_s, 7.0);
  EXPECT_EQ(events.size(), before + 1);
  f.handlers.update_goal(g1.id, api::GoalStatus::kActive, "", 3.0, 6.0);
  EXPECT_EQ(events.size(), before + 1);  // progress only
  f.handlers.update_goal(g1.id, api::GoalStatus::kAborted, "blocked for 10 s", 3.0, 6.0);
  back = api::goal_from_json(json::parse(f.call("GET", "/api/v1/goals/" + g1.id).body));
  EXPECT_EQ(back.status, api::GoalStatus::kAborted);
  EXPECT_EQ(back.reason, "blocked for 10 s");
  f.handlers.update_goal(g1.id, api::GoalStatus::kSucceeded, "", 0.0, 0.0);  // ended: left alone
  EXPECT_EQ(api::goal_from_json(json::parse(f.call("GET", "/api/v1/goals/" + g1.id).body)).status,
            api::GoalStatus::kAborted);

  // A client's cancel reaches the navigator.
  const auto g3 = api::goal_from_json(json::parse(f.call("POST", "/api/v1/goals", R"({"x":1,"y":1,"yaw":0})", true).body));
  ASSERT_EQ(f.call("DELETE", "/api/v1/goals/" + g3.id, "", true).status, 200);
  ASSERT_EQ(canceled.size(), 1u);
  EXPECT_EQ(canceled[0], g3.id);
}

TEST(ApiHandlers, EstopNeedsNoTokenAndBlocksTeleop) {
  Fixture f;
  ASSERT_EQ(f.call("POST", "/api/v1/estop").status, 200);
  EXPECT_TRUE(f.arbiter.estopped());
  EXPECT_EQ(f.decisions.back().source, api::CommandSource::kEstop);
  EXPECT_EQ(f.call("POST", "/api/v1/teleop", R"({"linear_mps":0.3,"angular_radps":0})", true).status, 409);
  EXPECT_EQ(f.call("POST", "/api/v1/goals", R"({"x":0,"y":0,"yaw":0})", true).status, 409);
  ASSERT_EQ(f.call("POST", "/api/v1/estop/release", "", true).status, 200);
  EXPECT_FALSE(f.arbiter.estopped());
}

TEST(ApiHandlers, SlamResetForwardsOr503) {
  Fixture f;
  EXPECT_EQ(f.call("POST", "/api/v1/slam/reset", "", true).status, 503);
  auto o = Fixture::make_options();
  int resets = 0;
  o.slam_reset = [&resets] { ++resets; };
  Fixture g(o);
  EXPECT_EQ(g.call("POST", "/api/v1/slam/reset", "", true).status, 202);
  EXPECT_EQ(resets, 1);
}

// POST /slam/map/save: a command (token), no body (the path is never the client's), the
// composition's answer as 200 {path, keyframes, bytes, milliseconds} or its error; 503 unwired.
TEST(ApiHandlers, SlamMapSaveAnswersWithTheFileOrWhyNot) {
  Fixture f;
  EXPECT_EQ(f.call("POST", "/api/v1/slam/map/save", "", true).status, 503);
  auto o = Fixture::make_options();
  int saves = 0;
  std::variant<api::MapSaved, api::ApiError> next = api::MapSaved{"/maps/lab.map", 42, 123456, 17.5};
  o.slam_save_map = [&] {
    ++saves;
    return next;
  };
  Fixture g(o);
  EXPECT_EQ(g.call("POST", "/api/v1/slam/map/save").status, 401);
  EXPECT_EQ(g.call("GET", "/api/v1/slam/map/save", "", true).status, 405);
  const Response body = g.call("POST", "/api/v1/slam/map/save", R"({"path":"/tmp/elsewhere.map"})", true);
  EXPECT_EQ(body.status, 400);
  EXPECT_NE(json::parse(body.body)["error"]["message"].get<std::string>().find("slam.save_map"), std::string::npos);
  EXPECT_EQ(saves, 0) << "a request with a body saved";
  const Response ok = g.call("POST", "/api/v1/slam/map/save", "", true);
  ASSERT_EQ(ok.status, 200) << ok.body;
  EXPECT_EQ(json::parse(ok.body), json::parse(R"({"path":"/maps/lab.map","keyframes":42,"bytes":123456,"milliseconds":17.5})"));
  next = api::ApiError{api::ErrorCode::kConflict, "the pipeline has no keyframes yet"};
  const Response no = g.call("POST", "/api/v1/slam/map/save", "", true);
  EXPECT_EQ(no.status, 409);
  EXPECT_EQ(code_of(no), "conflict");
  EXPECT_EQ(json::parse(no.body)["error"]["message"], "the pipeline has no keyframes yet");
  EXPECT_EQ(saves, 2);
  EXPECT_NE(g.call("GET", "/api/v1/metrics").body.find("route=\"/api/v1/slam/map/save\",status=\"409\""),
            std::string::npos);
}

TEST(ApiHandlers, OpenApiIsServed) {
  Fixture f;
  auto r = f.call("GET", "/api/v1/openapi.yaml");
  ASSERT_EQ(r.status, 200);
  EXPECT_NE(r.body.find("openapi: 3.0"), std::string::npos);
}

TEST(ApiHandlers, MetricsCountRequestsErrorsAndArbiter) {
  Fixture f;
  f.call("GET", "/api/v1/state");
  f.call("GET", "/api/v1/nope");
  f.call("POST", "/api/v1/teleop", "{", true);
  f.call("POST", "/api/v1/teleop", R"({"linear_mps":0.1,"angular_radps":0})", true);
  auto r = f.call("GET", "/api/v1/metrics");
  ASSERT_EQ(r.status, 200);
  EXPECT_NE(r.content_type.find("text/plain"), std::string::npos);
  const std::string& m = r.body;
  EXPECT_NE(m.find(R"(robotd_http_requests_total{route="/api/v1/state",status="200"} 1)"), std::string::npos) << m;
  EXPECT_NE(m.find(R"(robotd_http_requests_total{route="unknown",status="404"} 1)"), std::string::npos) << m;
  EXPECT_NE(m.find(R"(robotd_errors_total{code="bad_request"} 1)"), std::string::npos) << m;
  EXPECT_NE(m.find(R"(robotd_errors_total{code="not_found"} 1)"), std::string::npos) << m;
  EXPECT_NE(m.find(R"(robotd_teleop_messages_total{interface="http"} 1)"), std::string::npos) << m;
  EXPECT_NE(m.find("robotd_arbiter_teleop_messages_total 1"), std::string::npos) << m;
  EXPECT_NE(m.find("robotd_ws_clients 0"), std::string::npos) << m;
}

TEST(ApiHandlers, WebSocketProtocol) {
  Fixture f;
  WsClientState st;
  auto j = json::parse(f.handlers.handle_ws_message(R"({"type":"teleop","linear_mps":0.2,"angular_radps":0})", st));
  EXPECT_EQ(j["error"]["code"], "unauthorized");
  EXPECT_TRUE(f.decisions.empty());
  WsClientState a;
  EXPECT_EQ(json::parse(f.handlers.handle_ws_message(R"({"type":"auth","token":"secret"})", a))["type"], "auth_ok");
  EXPECT_EQ(f.handlers.handle_ws_message(R"({"type":"teleop","linear_mps":0.2,"angular_radps":0})", a), "");
  ASSERT_FALSE(f.decisions.empty());
  EXPECT_DOUBLE_EQ(f.decisions.back().linear_mps, 0.2);
  j = json::parse(f.handlers.handle_ws_message(R"({"type":"subscribe","channels":["state","events"]})", a));
  EXPECT_EQ(j["type"], "subscribed");
  EXPECT_EQ(a.channels.count("state"), 1u);
  EXPECT_EQ(json::parse(f.handlers.handle_ws_message(R"({"type":"subscribe","channels":["x"]})", a))["type"], "error");
  EXPECT_EQ(json::parse(f.handlers.handle_ws_message("{", a))["error"]["code"], "bad_request");
  j = json::parse(f.handlers.handle_ws_message(R"({"type":"goal","x":1,"y":2,"yaw":0})", a));
  EXPECT_EQ(j["type"], "goal_accepted");
  WsClientState late;
  f.handlers.handle_ws_message(R"({"type":"subscribe","channels":["state"]})", late);
  EXPECT_EQ(json::parse(f.handlers.handle_ws_message(R"({"type":"auth","token":"secret"})", late))["type"], "error");
}

}  // namespace
}  // namespace server::http
