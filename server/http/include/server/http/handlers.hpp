#pragma once
/// @file
/// server::http::ApiHandlers: the REST API (docs/api.md, api/openapi.yaml) as a function from
/// Request to Response, free of sockets and Boost (style.md item 11); the Beast server
/// (server/http/server.hpp) only moves bytes. Also the WebSocket message protocol
/// (api/websocket.md), the goal registry and the /metrics counters. Thread-safe.

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "api/messages.hpp"
#include "api/time.hpp"
#include "server/command_arbiter.hpp"
#include "server/state_bus.hpp"

namespace server::http {

/// An HTTP request as the handlers see it.
struct Request {
  std::string method;                          ///< "GET", "POST", ...
  std::string target;                          ///< path + query, e.g. "/api/v1/slip?since=3"
  std::map<std::string, std::string> headers;  ///< names lower-case
  std::string body;
};

/// An HTTP response.
struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::map<std::string, std::string> headers;  ///< extra headers (e.g. "Allow")
};

/// Construction options of ApiHandlers.
struct HandlerOptions {
  /// Bearer token every command needs (teleop, goals POST/DELETE, estop/release, slam/reset,
  /// slam/map/save).
  /// Empty: every command is refused with 401 (fail closed); the daemon always sets one.
  std::string token;
  /// Request bodies and WebSocket messages above this are refused (413). (default: 16 KiB)
  std::size_t max_body_bytes = 16 * 1024;
  /// Reported by /health and /metrics.
  std::string version = "0.0.0";
  /// Reported by /health; running on the simulator.
  bool simulation = false;
  /// File served at GET /api/v1/openapi.yaml, read once at construction (empty or unreadable:
  /// that route answers 404).
  std::string openapi_path;
  /// Called (on the request's thread) by POST /slam/reset; unset -> 503.
  std::function<void()> slam_reset;
  /// Called (on the request's thread, which waits for the file) by POST /slam/map/save: the map
  /// written to the configured path (200 with it) or why not (its error code and message).
  /// Unset -> 503. The request carries no body: the path is never the client's.
  std::function<std::variant<api::MapSaved, api::ApiError>()> slam_save_map;
  /// Time base of goal stamps; unset -> steady clock since construction.
  std::function<api::Time()> clock;
  /// More /metrics lines (Prometheus text) from the composition (daemon, DDS bridge, nav);
  /// called on the request's thread. Unset: none.
  std::function<std::string()> extra_metrics;
  /// The navigator: called (on the request's thread, no handler lock held) with each new goal
  /// before it is accepted; returns "" when the navigator takes it, else why it refuses (the
  /// request then fails with 409 and that reason, and the previous goal goes on). Unset: goals
  /// are only recorded.
  std::function<std::string(const api::Goal&)> start_goal;
  /// Called when a client cancels the active goal (DELETE /goals/{id}).
  std::function<void(const std::string& goal_id)> cancel_goal;
  /// Points per /trajectory or /slip response at most (the reply says `more`). (default: 10000)
  std::size_t max_series_points = 10000;
};

/// Per-connection WebSocket protocol state (owned by the session, used by handle_ws_message).
struct WsClientState {
  bool first_message = true;         ///< the next message is the first
  bool authenticated = false;        ///< a correct auth message came first
  std::set<std::string> channels;    ///< subscribed: "state", "trajectory", "slip", "events"
};

class ApiHandlers {
 public:
  /// `bus` and `arbiter` must outlive the handlers. Throws nothing for a missing openapi file.
  ApiHandlers(HandlerOptions options, StateBus& bus, CommandArbiter& arbiter);
  ApiHandlers(const ApiHandlers&) = delete;
  ApiHandlers& operator=(const ApiHandlers&) = delete;

  /// Every route under /api/v1 (anything else: 404). Never throws; counts the request.
  Response handle(const Request& request);

  /// One WebSocket text message from a client: returns the reply to send (JSON text; empty for
  /// none). Commands need state.authenticated. Never throws.
  std::string handle_ws_message(std::string_view text, WsClientState& state);

  /// Token check (constant time in the token length); false when no token is configured.
  bool token_ok(std::string_view presented) const;

  /// Receives every goal change (accepted, preempted, canceled), on the caller's thread, with
  /// no handler lock held. One listener (the server); set before serving.
  void set_goal_listener(std::function<void(const api::Goal&)> listener);

  /// The navigator's word on a goal: its status (active, succeeded, aborted, canceled), reason
  /// and progress. A change of status (or of the reason) is a goal event; progress alone just
  /// updates the resource. Unknown or already ended goals are left alone.
  void update_goal(const std::string& goal_id, api::GoalStatus status, const std::string& reason,
                   double distance_remaining_m, double eta_s);

  // ---- counters the server reports into /metrics ----
  void count_ws_client(int delta);         ///< +1 on open, -1 on close
  void count_ws_dropped_frames(std::uint64_t n);
  void count_ws_message();                 ///< each client message received
  void count_ws_error(api::ErrorCode code);///< e.g. kTooManyRequests on a flood close
  void count_http_error(std::string_view route, int status, api::ErrorCode code);
  std::int64_t ws_clients() const { return ws_clients_.load(); }

  StateBus& bus() { return bus_; }
  const HandlerOptions& options() const { return options_; }

  /// The /metrics route label of a path: the route pattern ("/api/v1/goals/{id}") or "unknown"
  /// (bounded label set whatever clients send).
  static std::string route_label(std::string_view path);

  /// The error body {"error": {"code", "message"}} as text.
  static std::string error_body(api::ErrorCode code, std::string_view message);

 private:
  Response route(const Request& request, std::string& route_label);
  Response error(api::ErrorCode code, std::string_view message);
  bool authorized(const Request& request) const;
  Response teleop(const api::TeleopCommand& command, bool from_ws);
  std::optional<api::Goal> submit_goal(const api::GoalRequest& request, std::string& error);
  std::string metrics_text() const;
  api::Time now() const;
  void count(std::string_view route, int status, std::optional<api::ErrorCode> code);
  void emit_goal(const api::Goal& goal);

  const HandlerOptions options_;
  StateBus& bus_;
  CommandArbiter& arbiter_;
  std::string openapi_;
  std::chrono::steady_clock::time_point start_;

  mutable std::mutex goals_mutex_;
  std::map<std::uint64_t, api::Goal> goals_;  // by number; at most 100 kept
  std::uint64_t next_goal_ = 1;
  std::optional<std::uint64_t> active_goal_;
  std::mutex submit_mutex_;  // one goal submission at a time (start_goal runs outside goals_mutex_)
  std::function<void(const api::Goal&)> goal_listener_;

  mutable std::mutex metrics_mutex_;
  std::map<std::pair<std::string, int>, std::uint64_t> requests_;
  std::map<std::string, std::uint64_t> errors_;
  std::uint64_t teleop_http_ = 0;
  std::uint64_t teleop_ws_ = 0;
  std::atomic<std::int64_t> ws_clients_{0};
  std::atomic<std::uint64_t> ws_dropped_{0};
  std::atomic<std::uint64_t> ws_messages_{0};
};

}  // namespace server::http
