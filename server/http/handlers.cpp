#include "server/http/handlers.hpp"

#include <charconv>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "api/json.hpp"
#include "api/messages_json.hpp"

namespace server::http {
namespace {

using nlohmann::json;
constexpr std::string_view kPrefix = "/api/v1";
constexpr std::size_t kMaxGoalsKept = 100;

struct Target {
  std::string path;
  std::map<std::string, std::string> query;
  bool query_ok = true;
};

Target split_target(const std::string& target) {
  Target t;
  auto q = target.find('?');
  t.path = target.substr(0, q);
  if (q == std::string::npos) return t;
  std::string rest = target.substr(q + 1);
  std::size_t pos = 0;
  while (pos <= rest.size() && !rest.empty()) {
    auto amp = rest.find('&', pos);
    std::string part = rest.substr(pos, amp == std::string::npos ? std::string::npos : amp - pos);
    auto eq = part.find('=');
    if (part.empty() || eq == std::string::npos || t.query.count(part.substr(0, eq))) {
      t.query_ok = false;
    } else {
      t.query[part.substr(0, eq)] = part.substr(eq + 1);
    }
    if (amp == std::string::npos) break;
    pos = amp + 1;
  }
  return t;
}

std::optional<std::uint64_t> parse_u64(const std::string& s) {
  std::uint64_t v = 0;
  if (s.empty()) return std::nullopt;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) return std::nullopt;
  return v;
}

Response json_response(int status, const json& j) {
  Response r;
  r.status = status;
  r.body = j.dump();
  return r;
}

std::string escape_label(std::string_view s) {
  std::string out;
  for (char c : s) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') { out += "\\n"; continue; }
    out += c;
  }
  return out;
}

std::string goal_id(std::uint64_t n) { return "g-" + std::to_string(n); }

std::optional<std::uint64_t> goal_number(std::string_view id) {
  if (id.size() < 3 || id.substr(0, 2) != "g-") return std::nullopt;
  return parse_u64(std::string(id.substr(2)));
}

constexpr const char* kNoNavigator =
    "suggestion recorded; no navigator is running yet, so nothing drives to this goal";

}  // namespace

ApiHandlers::ApiHandlers(HandlerOptions options, StateBus& bus, CommandArbiter& arbiter)
    : options_(std::move(options)), bus_(bus), arbiter_(arbiter),
      start_(std::chrono::steady_clock::now()) {
  if (!options_.openapi_path.empty()) {
    std::ifstream in(options_.openapi_path, std::ios::binary);
    if (in) {
      std::ostringstream ss;
      ss << in.rdbuf();
      openapi_ = ss.str();
    }
  }
}

api::Time ApiHandlers::now() const {
  if (options_.clock) return options_.clock();
  return api::Time::from_ns(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                std::chrono::steady_clock::now() - start_).count());
}

std::string ApiHandlers::error_body(api::ErrorCode code, std::string_view message) {
  return api::to_json(api::ApiError{code, std::string(message)}).dump();
}

Response ApiHandlers::error(api::ErrorCode code, std::string_view message) {
  Response r;
  r.status = api::http_status(code);
  r.body = error_body(code, message);
  return r;
}

bool ApiHandlers::token_ok(std::string_view presented) const {
  const std::string& t = options_.token;
  if (t.empty() || presented.size() != t.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < t.size(); ++i) diff |= static_cast<unsigned char>(t[i] ^ presented[i]);
  return diff == 0;
}

bool ApiHandlers::authorized(const Request& request) const {
  auto it = request.headers.find("authorization");
  if (it == request.headers.end()) return false;
  constexpr std::string_view kBearer = "Bearer ";
  std::string_view v = it->second;
  if (v.size() <= kBearer.size() || v.substr(0, kBearer.size()) != kBearer) return false;
  return token_ok(v.substr(kBearer.size()));
}

void ApiHandlers::set_goal_listener(std::function<void(const api::Goal&)> listener) {
  std::lock_guard lock(goals_mutex_);
  goal_listener_ = std::move(listener);
}

void ApiHandlers::emit_goal(const api::Goal& goal) {
  std::function<void(const api::Goal&)> l;
  {
    std::lock_guard lock(goals_mutex_);
    l = goal_listener_;
  }
  if (l) l(goal);
}

void ApiHandlers::count(std::string_view route, int status, std::optional<api::ErrorCode> code) {
  std::lock_guard lock(metrics_mutex_);
  ++requests_[{std::string(route), status}];
  if (code) ++errors_[std::string(api::to_string(*code))];
}

void ApiHandlers::count_http_error(std::string_view route, int status, api::ErrorCode code) {
  count(route, status, code);
}
void ApiHandlers::count_ws_client(int delta) { ws_clients_ += delta; }
void ApiHandlers::count_ws_dropped_frames(std::uint64_t n) { ws_dropped_ += n; }
void ApiHandlers::count_ws_message() { ++ws_messages_; }
void ApiHandlers::count_ws_error(api::ErrorCode code) {
  std::lock_guard lock(metrics_mutex_);
  ++errors_[std::string(api::to_string(code))];
  ++requests_[{"/api/v1/stream", api::http_status(code)}];
}

Response ApiHandlers::handle(const Request& request) {
  std::string label = "unknown";
  Response r;
  try {
    r = route(request, label);
  } catch (const std::exception& e) {
    r = error(api::ErrorCode::kInternal, e.what());
  }
  std::optional<api::ErrorCode> code;
  if (r.status >= 400) {
    try {
      auto j = json::parse(r.body);
      auto c = api::error_code_from_string(j.at("error").at("code").get<std::string>());
      if (c) code = c;
    } catch (const json::exception&) {
    }
  }
  if (r.status >= 400 && !code) {
    std::lock_guard lock(metrics_mutex_);
    ++requests_[{label, r.status}];
    ++errors_[r.status == 503 ? "unavailable" : "other"];
  } else {
    count(label, r.status, code);
  }
  return r;
}

Response ApiHandlers::teleop(const api::TeleopCommand& command, bool from_ws) {
  {
    std::lock_guard lock(metrics_mutex_);
    ++(from_ws ? teleop_ws_ : teleop_http_);
  }
  if (arbiter_.estopped()) {
    arbiter_.teleop(command);  // counted by the arbiter as ignored
    return error(api::ErrorCode::kConflict, "e-stop is latched: release it first");
  }
  auto d = arbiter_.teleop(command);
  return json_response(200, {{"linear_mps", d.linear_mps},
                             {"angular_radps", d.angular_radps},
                             {"source", api::to_string(d.source)},
                             {"clamped", d.clamped}});
}

std::optional<api::Goal> ApiHandlers::submit_goal(const api::GoalRequest& req, std::string& err) {
  if (arbiter_.estopped()) {
    err = "e-stop is latched: release it first";
    return std::nullopt;
  }
  std::lock_guard submit_lock(submit_mutex_);
  std::vector<api::Goal> changed;
  api::Goal g;
  std::uint64_t n = 0;
  {
    std::lock_guard lock(goals_mutex_);
    n = next_goal_;
  }
  g.id = goal_id(n);
  g.x = req.x;
  g.y = req.y;
  g.yaw = req.yaw;
  g.status = api::GoalStatus::kAccepted;
  g.reason = options_.start_goal ? "" : kNoNavigator;
  g.accepted_at = now();
  g.updated_at = g.accepted_at;
  if (options_.start_goal) {
    const std::string why = options_.start_goal(g);
    if (!why.empty()) {
      err = "the navigator refuses the goal: " + why;
      return std::nullopt;
    }
  }
  {
    std::lock_guard lock(goals_mutex_);
    const api::Time t = g.accepted_at;
    next_goal_ = n + 1;
    if (active_goal_) {
      auto it = goals_.find(*active_goal_);
      if (it != goals_.end() && (it->second.status == api::GoalStatus::kAccepted ||
                                 it->second.status == api::GoalStatus::kActive)) {
        it->second.status = api::GoalStatus::kCanceled;
        it->second.reason = "preempted by " + goal_id(n);
        it->second.updated_at = t;
        changed.push_back(it->second);
      }
    }
    goals_[n] = g;
    active_goal_ = n;
    while (goals_.size() > kMaxGoalsKept) goals_.erase(goals_.begin());
  }
  arbiter_.clear_goal();
  changed.push_back(g);
  for (const auto& c : changed) emit_goal(c);
  return g;
}

void ApiHandlers::update_goal(const std::string& id, api::GoalStatus status, const std::string& reason,
                              double distance_remaining_m, double eta_s) {
  const auto n = goal_number(id);
  if (!n) return;
  std::optional<api::Goal> changed;
  {
    std::lock_guard lock(goals_mutex_);
    auto it = goals_.find(*n);
    if (it == goals_.end()) return;
    api::Goal& g = it->second;
    if (g.status != api::GoalStatus::kAccepted && g.status != api::GoalStatus::kActive) return;
    const bool event = g.status != status || g.reason != reason;
    g.distance_remaining_m = distance_remaining_m;
    g.eta_s = eta_s;
    if (event) {
      g.status = status;
      g.reason = reason;
      g.updated_at = now();
      if (status != api::GoalStatus::kAccepted && status != api::GoalStatus::kActive && active_goal_ == *n)
        active_goal_.reset();
      changed = g;
    }
  }
  if (changed) emit_goal(*changed);
}

std::string ApiHandlers::metrics_text() const {
  std::ostringstream o;
  o << "# HELP robotd_info Build and mode of the daemon.\n# TYPE robotd_info gauge\n"
    << "robotd_info{version=\"" << escape_label(options_.version) << "\",simulation=\""
    << (options_.simulation ? "true" : "false") << "\"} 1\n";
  {
    std::lock_guard lock(metrics_mutex_);
    o << "# HELP robotd_http_requests_total Requests by route and status.\n"
         "# TYPE robotd_http_requests_total counter\n";
    for (const auto& [k, v] : requests_)
      o << "robotd_http_requests_total{route=\"" << escape_label(k.first) << "\",status=\""
        << k.second << "\"} " << v << "\n";
    o << "# HELP robotd_errors_total Error responses by error code.\n"
         "# TYPE robotd_errors_total counter\n";
    for (const auto& [k, v] : errors_)
      o << "robotd_errors_total{code=\"" << escape_label(k) << "\"} " << v << "\n";
    o << "# HELP robotd_teleop_messages_total Teleop messages received.\n"
         "# TYPE robotd_teleop_messages_total counter\n"
      << "robotd_teleop_messages_total{interface=\"http\"} " << teleop_http_ << "\n"
      << "robotd_teleop_messages_total{interface=\"websocket\"} " << teleop_ws_ << "\n";
  }
  o << "# HELP robotd_ws_clients Open WebSocket sessions.\n# TYPE robotd_ws_clients gauge\n"
    << "robotd_ws_clients " << ws_clients_.load() << "\n"
    << "# HELP robotd_ws_dropped_frames_total Outgoing frames dropped on full session queues.\n"
       "# TYPE robotd_ws_dropped_frames_total counter\n"
    << "robotd_ws_dropped_frames_total " << ws_dropped_.load() << "\n"
    << "# HELP robotd_ws_messages_total WebSocket client messages received.\n"
       "# TYPE robotd_ws_messages_total counter\n"
    << "robotd_ws_messages_total " << ws_messages_.load() << "\n";
  const ArbiterCounters c = arbiter_.counters();
  auto counter = [&o](const char* name, std::uint64_t v) {
    o << "# TYPE robotd_arbiter_" << name << "_total counter\nrobotd_arbiter_" << name
      << "_total " << v << "\n";
  };
  counter("teleop_messages", c.teleop_messages);
  counter("goal_suggestions", c.goal_suggestions);
  counter("clamped", c.clamped);
  counter("deadman_expiries", c.deadman_expiries);
  counter("ignored_during_estop", c.ignored_during_estop);
  counter("rejected_non_finite", c.rejected_non_finite);
  counter("estops", c.estops);
  counter("releases", c.releases);
  counter("handoffs", c.handoffs);
  o << "# TYPE robotd_estop gauge\nrobotd_estop " << (arbiter_.estopped() ? 1 : 0) << "\n";
  const BusVersions v = bus_.versions();
  o << "# TYPE robotd_state_version gauge\nrobotd_state_version " << v.state << "\n"
    << "# TYPE robotd_trajectory_last_seq gauge\nrobotd_trajectory_last_seq " << v.trajectory
    << "\n# TYPE robotd_slip_last_seq gauge\nrobotd_slip_last_seq " << v.slip << "\n"
    << "# HELP robotd_trajectory_revision Rewrites of the estimated trajectory (loop closure).\n"
       "# TYPE robotd_trajectory_revision gauge\nrobotd_trajectory_revision " << v.trajectory_revision << "\n";
  if (options_.extra_metrics) o << options_.extra_metrics();
  return o.str();
}

std::string ApiHandlers::route_label(std::string_view path) {
  static const std::set<std::string, std::less<>> kRoutes = {
      "/health", "/state", "/trajectory", "/slip", "/map", "/metrics", "/openapi.yaml", "/stream",
      "/teleop", "/goals", "/estop", "/estop/release", "/slam/reset", "/slam/map/save"};
  if (path.substr(0, kPrefix.size()) != kPrefix) return "unknown";
  const std::string_view sub = path.substr(kPrefix.size());
  if (kRoutes.count(sub)) return std::string(path);
  if (sub.substr(0, 7) == "/goals/" && sub.size() > 7 && sub.find('/', 7) == std::string_view::npos)
    return std::string(kPrefix) + "/goals/{id}";
  return "unknown";
}

Response ApiHandlers::route(const Request& req, std::string& label) {
  using api::ErrorCode;
  const Target t = split_target(req.target);
  const std::string& p = t.path;
  if (p.compare(0, kPrefix.size(), kPrefix) != 0 ||
      (p.size() > kPrefix.size() && p[kPrefix.size()] != '/'))
    return error(ErrorCode::kNotFound, "no route " + p);
  const std::string sub = p.substr(kPrefix.size());

  // Route table: path -> allowed methods.
  std::string allow;
  bool command = false;
  if (sub == "/health" || sub == "/state" || sub == "/trajectory" || sub == "/slip" ||
      sub == "/map" || sub == "/metrics" || sub == "/openapi.yaml" || sub == "/stream") {
    allow = "GET";
  } else if (sub == "/teleop" || sub == "/goals" || sub == "/estop" || sub == "/estop/release" ||
             sub == "/slam/reset" || sub == "/slam/map/save") {
    allow = "POST";
    command = sub != "/estop";
  } else if (sub.rfind("/goals/", 0) == 0 && sub.size() > 7 && sub.find('/', 7) == std::string::npos) {
    allow = "GET, DELETE";
    command = req.method == "DELETE";
  } else {
    return error(ErrorCode::kNotFound, "no route " + p);
  }
  label = route_label(p);
  const bool allowed = req.method == allow ||
                       (allow == "GET, DELETE" && (req.method == "GET" || req.method == "DELETE"));
  if (!allowed) {
    Response r = error(ErrorCode::kMethodNotAllowed, req.method + " not allowed on " + p +
                                                         " (allowed: " + allow + ")");
    r.headers["Allow"] = allow;
    return r;
  }
  if (req.body.size() > options_.max_body_bytes)
    return error(ErrorCode::kPayloadTooLarge,
                 "body over " + std::to_string(options_.max_body_bytes) + " bytes");
  if (command && !authorized(req))
    return error(ErrorCode::kUnauthorized, "missing or wrong Authorization: Bearer <token>");
  if (!t.query_ok) return error(ErrorCode::kBadRequest, "malformed query string");
  auto no_query = [&]() -> std::optional<Response> {
    if (!t.query.empty())
      return error(ErrorCode::kBadRequest, "unknown query parameter " + t.query.begin()->first);
    return std::nullopt;
  };
  auto parse_body = [&](json& out) -> std::optional<Response> {
    try {
      out = json::parse(req.body);
    } catch (const json::exception& e) {
      return error(ErrorCode::kBadRequest, std::string("malformed JSON: ") + e.what());
    }
    return std::nullopt;
  };

  if (sub != "/trajectory" && sub != "/slip")
    if (auto e = no_query()) return *e;

  if (sub == "/health") {
    const double up = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    return json_response(200, {{"status", "ok"}, {"version", options_.version},
                               {"simulation", options_.simulation}, {"uptime_s", up}});
  }
  if (sub == "/state") {
    auto s = bus_.state();
    json j = api::to_json(s.value);
    return json_response(200, j);
  }
  if (sub == "/trajectory" || sub == "/slip") {
    std::uint64_t since = 0;
    TrajectoryKind kind = TrajectoryKind::kEstimated;
    for (const auto& [k, v] : t.query) {
      if (k == "since") {
        auto n = parse_u64(v);
        if (!n) return error(ErrorCode::kBadRequest, "since: not an unsigned integer");
        since = *n;
      } else if (k == "kind" && sub == "/trajectory") {
        if (v == "estimated") kind = TrajectoryKind::kEstimated;
        else if (v == "ground_truth") kind = TrajectoryKind::kGroundTruth;
        else return error(ErrorCode::kBadRequest, "kind: expected estimated or ground_truth");
      } else {
        return error(ErrorCode::kBadRequest, "unknown query parameter " + k);
      }
    }
    json j;
    json pts = json::array();
    if (sub == "/trajectory") {
      auto s = bus_.trajectory_since(kind, since, options_.max_series_points);
      for (const auto& pt : s.points) pts.push_back(api::to_json(pt));
      j = {{"kind", kind == TrajectoryKind::kEstimated ? "estimated" : "ground_truth"},
           {"first_seq", s.first_seq}, {"last_seq", s.last_seq},
           {"truncated", s.truncated}, {"more", s.more}, {"revision", s.revision}};
    } else {
      auto s = bus_.slip_since(since, options_.max_series_points);
      for (const auto& pt : s.points) pts.push_back(api::to_json(pt));
      j = {{"first_seq", s.first_seq}, {"last_seq", s.last_seq},
           {"truncated", s.truncated}, {"more", s.more}};
    }
    j["points"] = std::move(pts);
    return json_response(200, j);
  }
  if (sub == "/map") {
    const MapSnapshot m = bus_.map();
    if (m.version == 0 || !m.payload)
      return error(ErrorCode::kNotFound, "no map yet: the navigator publishes one once depth frames arrive");
    Response r;
    r.body = *m.payload;
    return r;
  }
  if (sub == "/metrics") {
    Response r;
    r.content_type = "text/plain; version=0.0.4; charset=utf-8";
    r.body = metrics_text();
    return r;
  }
  if (sub == "/openapi.yaml") {
    if (openapi_.empty()) return error(ErrorCode::kNotFound, "openapi.yaml not available");
    Response r;
    r.content_type = "application/yaml";
    r.body = openapi_;
    return r;
  }
  if (sub == "/stream")
    return error(ErrorCode::kBadRequest, "WebSocket upgrade required on /api/v1/stream");
  if (sub == "/teleop") {
    json j;
    if (auto e = parse_body(j)) return *e;
    api::TeleopCommand c;
    try {
      c = api::teleop_from_json(j);
    } catch (const api::JsonError& e) {
      return error(ErrorCode::kBadRequest, e.what());
    } catch (const json::exception& e) {
      return error(ErrorCode::kBadRequest, e.what());
    }
    return teleop(c, false);
  }
  if (sub == "/goals") {
    json j;
    if (auto e = parse_body(j)) return *e;
    api::GoalRequest g;
    try {
      g = api::goal_request_from_json(j);
    } catch (const api::JsonError& e) {
      return error(ErrorCode::kBadRequest, e.what());
    } catch (const json::exception& e) {
      return error(ErrorCode::kBadRequest, e.what());
    }
    std::string err;
    auto goal = submit_goal(g, err);
    if (!goal) return error(ErrorCode::kConflict, err);
    Response r = json_response(202, api::to_json(*goal));
    r.headers["Location"] = std::string(kPrefix) + "/goals/" + goal->id;
    return r;
  }
  if (sub.rfind("/goals/", 0) == 0) {
    const std::string id = sub.substr(7);
    auto n = goal_number(id);
    std::optional<api::Goal> changed;
    api::Goal out;
    {
      std::lock_guard lock(goals_mutex_);
      auto it = n ? goals_.find(*n) : goals_.end();
      if (it == goals_.end()) return error(ErrorCode::kNotFound, "no goal " + id);
      if (req.method == "DELETE") {
        auto& g = it->second;
        if (g.status != api::GoalStatus::kAccepted && g.status != api::GoalStatus::kActive)
          return error(ErrorCode::kConflict,
                       "goal " + id + " already ended (" + std::string(api::to_string(g.status)) + ")");
        g.status = api::GoalStatus::kCanceled;
        g.reason = "canceled by client";
        g.updated_at = now();
        if (active_goal_ == *n) active_goal_.reset();
        changed = g;
      }
      out = it->second;
    }
    if (changed) {
      if (options_.cancel_goal) options_.cancel_goal(changed->id);
      arbiter_.clear_goal();
      emit_goal(*changed);
    }
    return json_response(200, api::to_json(out));
  }
  if (sub == "/estop") {
    arbiter_.estop();
    return json_response(200, {{"estop", true}});
  }
  if (sub == "/estop/release") {
    arbiter_.release();
    return json_response(200, {{"estop", false}});
  }
  if (sub == "/slam/reset") {
    if (!options_.slam_reset) {
      Response r;
      r.status = 503;
      r.body = json{{"error", {{"code", "unavailable"}, {"message", "no SLAM engine attached"}}}}.dump();
      return r;
    }
    options_.slam_reset();
    return json_response(202, {{"accepted", true}});
  }
  if (sub == "/slam/map/save") {
    if (!req.body.empty())
      return error(ErrorCode::kBadRequest,
                   "POST /slam/map/save takes no body: the map is written to the configured slam.save_map only");
    if (!options_.slam_save_map) {
      Response r;
      r.status = 503;
      r.body = json{{"error", {{"code", "unavailable"}, {"message", "no SLAM engine attached"}}}}.dump();
      return r;
    }
    const auto result = options_.slam_save_map();
    if (const auto* e = std::get_if<api::ApiError>(&result)) return error(e->code, e->message);
    return json_response(200, api::to_json(std::get<api::MapSaved>(result)));
  }
  return error(ErrorCode::kNotFound, "no route " + p);
}

std::string ApiHandlers::handle_ws_message(std::string_view text, WsClientState& st) {
  using api::ErrorCode;
  count_ws_message();
  const bool first = st.first_message;
  st.first_message = false;
  auto err = [&](ErrorCode c, std::string_view m) {
    count_ws_error(c);
    json j = json::parse(error_body(c, m));
    j["type"] = "error";
    return j.dump();
  };
  if (text.size() > options_.max_body_bytes) return err(ErrorCode::kPayloadTooLarge, "message too large");
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    return err(ErrorCode::kBadRequest, std::string("malformed JSON: ") + e.what());
  }
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string())
    return err(ErrorCode::kBadRequest, "message: expected an object with a string \"type\"");
  const std::string type = j["type"].get<std::string>();
  json body = j;
  body.erase("type");
  try {
    if (type == "auth") {
      if (!first) return err(ErrorCode::kBadRequest, "auth: must be the first message");
      if (body.size() != 1 || !body.contains("token") || !body["token"].is_string())
        return err(ErrorCode::kBadRequest, "auth: expected {\"type\":\"auth\",\"token\":\"...\"}");
      if (!token_ok(body["token"].get<std::string>()))
        return err(ErrorCode::kUnauthorized, "auth: wrong token");
      st.authenticated = true;
      return json{{"type", "auth_ok"}}.dump();
    }
    if (type == "subscribe") {
      if (body.size() != 1 || !body.contains("channels") || !body["channels"].is_array())
        return err(ErrorCode::kBadRequest, "subscribe: expected channels: [...]");
      std::set<std::string> ch;
      for (const auto& c : body["channels"]) {
        if (!c.is_string()) return err(ErrorCode::kBadRequest, "subscribe.channels: strings expected");
        const auto s = c.get<std::string>();
        if (s != "state" && s != "trajectory" && s != "slip" && s != "events" && s != "map")
          return err(ErrorCode::kBadRequest, "subscribe.channels: unknown channel " + s);
        ch.insert(s);
      }
      st.channels = std::move(ch);
      return json{{"type", "subscribed"}, {"channels", st.channels}}.dump();
    }
    if (type == "teleop") {
      if (!st.authenticated) return err(ErrorCode::kUnauthorized, "teleop: send auth first");
      api::TeleopCommand c = api::teleop_from_json(body);
      Response r = teleop(c, true);
      if (r.status != 200) {
        count_ws_error(ErrorCode::kConflict);
        json e = json::parse(r.body);
        e["type"] = "error";
        return e.dump();
      }
      return {};  // no reply per teleop message (10+ Hz)
    }
    if (type == "goal") {
      if (!st.authenticated) return err(ErrorCode::kUnauthorized, "goal: send auth first");
      api::GoalRequest g = api::goal_request_from_json(body);
      std::string e;
      auto goal = submit_goal(g, e);
      if (!goal) return err(ErrorCode::kConflict, e);
      return json{{"type", "goal_accepted"}, {"goal", api::to_json(*goal)}}.dump();
    }
  } catch (const api::JsonError& e) {
    return err(ErrorCode::kBadRequest, e.what());
  } catch (const json::exception& e) {
    return err(ErrorCode::kBadRequest, e.what());
  }
  return err(ErrorCode::kBadRequest, "unknown message type " + type);
}

}  // namespace server::http
