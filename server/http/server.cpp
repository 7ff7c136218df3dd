// The only translation unit with Boost.Beast/Asio: listener, http_session, websocket_session and
// broadcaster, in the shape of Beast's chat-multi and advanced-server examples.
#include "server/http/server.hpp"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <deque>
#include <fstream>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include "api/messages_json.hpp"

namespace server::http {
namespace {

namespace beast = boost::beast;
namespace bhttp = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using nlohmann::json;
using Frame = std::shared_ptr<const std::string>;

class WsSession;

Frame state_frame(StateBus& bus) {
  const auto s = bus.state();
  return std::make_shared<const std::string>(
      json{{"type", "state"}, {"version", s.version}, {"data", api::to_json(s.value)}}.dump());
}

// The map channel's frame: {"type":"map","version":N,"data":<the map payload, GET /map's body>};
// null when there is no map yet. The payload is already JSON text, so it is spliced, not parsed.
Frame map_frame(StateBus& bus) {
  const MapSnapshot m = bus.map();
  if (m.version == 0 || !m.payload) return nullptr;
  return std::make_shared<const std::string>(R"({"type":"map","version":)" + std::to_string(m.version) +
                                             R"(,"data":)" + *m.payload + "}");
}

/// Holds the open sessions as weak_ptrs (chat-multi's shared_state).
class Broadcaster {
 public:
  void join(const std::shared_ptr<WsSession>& s) {
    std::lock_guard lock(mutex_);
    sessions_.push_back(s);
  }
  /// Hands `frame` to every session subscribed to `channel` (each on its own strand).
  void send(const Frame& frame, const char* channel, bool droppable);

 private:
  std::mutex mutex_;
  std::vector<std::weak_ptr<WsSession>> sessions_;
};

struct Context {
  ServerOptions opts;
  ApiHandlers& handlers;
  Broadcaster broadcaster;
  std::uint16_t port = 0;
};

void fail(beast::error_code ec, const char* what) {
  (void)ec;
  (void)what;  // normal on disconnects; counted where it matters
}

std::string_view sv(beast::string_view s) { return {s.data(), s.size()}; }

std::string lower(std::string_view s) {
  std::string out(s);
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view mime_type(std::string_view path) {
  const auto dot = path.rfind('.');
  const std::string ext = dot == std::string_view::npos ? "" : lower(path.substr(dot));
  if (ext == ".html" || ext == ".htm") return "text/html; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".gif") return "image/gif";
  if (ext == ".ico") return "image/vnd.microsoft.icon";
  if (ext == ".txt") return "text/plain; charset=utf-8";
  if (ext == ".yaml" || ext == ".yml") return "application/yaml";
  if (ext == ".wasm") return "application/wasm";
  if (ext == ".map") return "application/json";
  return "application/octet-stream";
}

Response static_file(const Context& ctx, const Request& req) {
  std::string path = req.target.substr(0, req.target.find('?'));
  auto err = [](api::ErrorCode c, std::string_view m) {
    Response r;
    r.status = api::http_status(c);
    r.body = ApiHandlers::error_body(c, m);
    return r;
  };
  if (req.method != "GET" && req.method != "HEAD") {
    Response r = err(api::ErrorCode::kMethodNotAllowed, "static files: GET only");
    r.headers["Allow"] = "GET, HEAD";
    return r;
  }
  if (path.find("..") != std::string::npos || path.find('\\') != std::string::npos ||
      path.find('\0') != std::string::npos || path.empty() || path[0] != '/')
    return err(api::ErrorCode::kBadRequest, "illegal path");
  if (ctx.opts.doc_root.empty()) return err(api::ErrorCode::kNotFound, "no such file");
  if (path.back() == '/') path += "index.html";
  std::ifstream in(ctx.opts.doc_root + path, std::ios::binary);
  if (!in) return err(api::ErrorCode::kNotFound, "no such file " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  Response r;
  r.content_type = std::string(mime_type(path));
  r.body = ss.str();
  return r;
}

bool origin_ok(const Context& ctx, std::string_view origin) {
  const std::string port = std::to_string(ctx.port);
  return origin == "http://" + ctx.opts.host + ":" + port || origin == "http://localhost:" + port ||
         origin == "http://127.0.0.1:" + port;
}

// ---------------------------------------------------------------------------------------------
class WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(tcp::socket&& socket, Context& ctx) : ws_(std::move(socket)), ctx_(ctx) {}
  ~WsSession() {
    if (counted_) ctx_.handlers.count_ws_client(-1);
  }

  void run(bhttp::request<bhttp::string_body> req) {
    net::dispatch(ws_.get_executor(), [self = shared_from_this(), req = std::move(req)]() mutable {
      self->on_run(std::move(req));
    });
  }

  /// Any thread: queues `frame` if this session subscribed to `channel`.
  void deliver(const Frame& frame, const char* channel, bool droppable) {
    net::post(ws_.get_executor(), [self = shared_from_this(), frame, channel, droppable] {
      if (self->closing_ || !self->st_.channels.count(channel)) return;
      self->enqueue(frame, droppable);
    });
  }

 private:
  struct Item {
    Frame frame;
    bool droppable;
  };

  void on_run(bhttp::request<bhttp::string_body> req) {
    beast::get_lowest_layer(ws_).expires_never();
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.set_option(websocket::stream_base::decorator([v = ctx_.handlers.options().version](
                                                         websocket::response_type& res) {
      res.set(bhttp::field::server, "robotd/" + v);
    }));
    ws_.read_message_max(ctx_.opts.ws_max_message_bytes);
    ws_.async_accept(req, beast::bind_front_handler(&WsSession::on_accept, shared_from_this()));
  }

  void on_accept(beast::error_code ec) {
    if (ec) return fail(ec, "accept");
    counted_ = true;
    ctx_.handlers.count_ws_client(+1);
    ctx_.broadcaster.join(shared_from_this());
    window_start_ = std::chrono::steady_clock::now();
    do_read();
  }

  void do_read() {
    ws_.async_read(buffer_, beast::bind_front_handler(&WsSession::on_read, shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec) {
      if (ec == websocket::error::message_too_big)
        ctx_.handlers.count_ws_error(api::ErrorCode::kPayloadTooLarge);
      closing_ = true;
      return fail(ec, "read");
    }
    const auto now = std::chrono::steady_clock::now();
    if (now - window_start_ >= std::chrono::seconds(1)) {
      window_start_ = now;
      window_count_ = 0;
    }
    if (++window_count_ > ctx_.opts.ws_max_messages_per_s) {
      ctx_.handlers.count_ws_error(api::ErrorCode::kTooManyRequests);
      closing_ = true;
      ws_.async_close(websocket::close_reason(websocket::close_code::policy_error, "rate limit"),
                      [self = shared_from_this()](beast::error_code) {});
      return;
    }
    const std::string text = beast::buffers_to_string(buffer_.data());
    buffer_.consume(buffer_.size());
    const bool had_state = st_.channels.count("state") > 0;
    const bool had_map = st_.channels.count("map") > 0;
    std::string reply = ctx_.handlers.handle_ws_message(text, st_);
    if (!reply.empty()) enqueue(std::make_shared<const std::string>(std::move(reply)), false);
    // A new state subscriber gets the latest state at once, not at the next change.
    if (!had_state && st_.channels.count("state") && ctx_.handlers.bus().versions().state > 0)
      enqueue(state_frame(ctx_.handlers.bus()), true);
    // ... and a new map subscriber the current map.
    if (!had_map && st_.channels.count("map"))
      if (auto f = map_frame(ctx_.handlers.bus())) enqueue(f, true);
    do_read();
  }

  void enqueue(const Frame& frame, bool droppable) {
    queue_.push_back({frame, droppable});
    if (queue_.size() > ctx_.opts.ws_queue_limit) {
      // Never touch the frame being written (front while writing_).
      const std::size_t first = writing_ ? 1 : 0;
      auto it = std::find_if(queue_.begin() + static_cast<std::ptrdiff_t>(first), queue_.end(),
                             [](const Item& i) { return i.droppable; });
      if (it == queue_.end()) it = queue_.begin() + static_cast<std::ptrdiff_t>(first);
      queue_.erase(it);
      ctx_.handlers.count_ws_dropped_frames(1);
    }
    if (!writing_) do_write();
  }

  void do_write() {
    writing_ = true;
    ws_.text(true);
    ws_.async_write(net::buffer(*queue_.front().frame),
                    beast::bind_front_handler(&WsSession::on_write, shared_from_this()));
  }

  void on_write(beast::error_code ec, std::size_t) {
    writing_ = false;
    if (ec) {
      closing_ = true;
      return fail(ec, "write");
    }
    queue_.pop_front();
    if (!queue_.empty()) do_write();
  }

  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  Context& ctx_;
  WsClientState st_;
  std::deque<Item> queue_;
  bool writing_ = false;
  bool closing_ = false;
  bool counted_ = false;
  std::chrono::steady_clock::time_point window_start_;
  int window_count_ = 0;
};

void Broadcaster::send(const Frame& frame, const char* channel, bool droppable) {
  std::vector<std::shared_ptr<WsSession>> live;
  {
    std::lock_guard lock(mutex_);
    live.reserve(sessions_.size());
    auto out = sessions_.begin();
    for (auto& w : sessions_) {
      if (auto s = w.lock()) {
        live.push_back(std::move(s));
        *out++ = w;
      }
    }
    sessions_.erase(out, sessions_.end());
  }
  for (auto& s : live) s->deliver(frame, channel, droppable);
}

// ---------------------------------------------------------------------------------------------
class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket&& socket, Context& ctx) : stream_(std::move(socket)), ctx_(ctx) {}

  void run() {
    net::dispatch(stream_.get_executor(),
                  beast::bind_front_handler(&HttpSession::do_read, shared_from_this()));
  }

 private:
  void do_read() {
    parser_.emplace();
    parser_->body_limit(ctx_.handlers.options().max_body_bytes);
    parser_->header_limit(16 * 1024);
    stream_.expires_after(ctx_.opts.http_idle_timeout);
    bhttp::async_read(stream_, buffer_, *parser_,
                      beast::bind_front_handler(&HttpSession::on_read, shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec == bhttp::error::end_of_stream) return do_close();
    if (ec == bhttp::error::body_limit) {
      const auto& h = parser_->get();
      std::string target(sv(h.target()));
      ctx_.handlers.count_http_error(ApiHandlers::route_label(target.substr(0, target.find('?'))), 413,
                                     api::ErrorCode::kPayloadTooLarge);
      Response r;
      r.status = 413;
      r.body = ApiHandlers::error_body(api::ErrorCode::kPayloadTooLarge,
                                       "body over " +
                                           std::to_string(ctx_.handlers.options().max_body_bytes) +
                                           " bytes");
      return write(r, h.version(), false);
    }
    if (ec) return fail(ec, "read");
    auto& req = parser_->get();
    const std::string target(sv(req.target()));
    const std::string path = target.substr(0, target.find('?'));

    if (websocket::is_upgrade(req)) {
      if (path != "/api/v1/stream") {
        Response r;
        r.status = 404;
        r.body = ApiHandlers::error_body(api::ErrorCode::kNotFound, "no WebSocket at " + path);
        return write(r, req.version(), false);
      }
      auto origin = req.find(bhttp::field::origin);
      if (origin != req.end() && !origin_ok(ctx_, sv(origin->value()))) {
        Response r;
        r.status = 403;
        r.body = json{{"error", {{"code", "forbidden"}, {"message", "Origin not allowed"}}}}.dump();
        ctx_.handlers.count_http_error("/api/v1/stream", 403, api::ErrorCode::kUnauthorized);
        return write(r, req.version(), false);
      }
      stream_.expires_never();
      std::make_shared<WsSession>(stream_.release_socket(), ctx_)->run(parser_->release());
      return;
    }

    Request r;
    r.method = std::string(sv(req.method_string()));
    r.target = target;
    for (const auto& f : req) r.headers[lower(sv(f.name_string()))] = std::string(sv(f.value()));
    r.body = std::move(req.body());
    Response res = path.rfind("/api/", 0) == 0 || path == "/api" ? ctx_.handlers.handle(r)
                                                                 : static_file(ctx_, r);
    if (req.method() == bhttp::verb::head) res.body.clear();
    write(res, req.version(), req.keep_alive());
  }

  void write(const Response& r, unsigned version, bool keep_alive) {
    auto res = std::make_shared<bhttp::response<bhttp::string_body>>(
        static_cast<bhttp::status>(r.status), version);
    res->set(bhttp::field::server, "robotd/" + ctx_.handlers.options().version);
    res->set(bhttp::field::content_type, r.content_type);
    for (const auto& [k, v] : r.headers) res->set(k, v);
    res->keep_alive(keep_alive);
    res->body() = r.body;
    res->prepare_payload();
    bhttp::async_write(stream_, *res,
                       [self = shared_from_this(), res, keep_alive](beast::error_code ec, std::size_t) {
                         if (ec) return fail(ec, "write");
                         if (!keep_alive) return self->do_close();
                         self->do_read();
                       });
  }

  void do_close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  }

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  Context& ctx_;
  std::optional<bhttp::request_parser<bhttp::string_body>> parser_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------
struct Server::Impl {
  Impl(ServerOptions o, ApiHandlers& h) : ctx{std::move(o), h, {}, 0}, acceptor(ioc), timer(net::make_strand(ioc)) {}

  void do_accept() {
    acceptor.async_accept(net::make_strand(ioc), [this](beast::error_code ec, tcp::socket socket) {
      if (ec == net::error::operation_aborted || !acceptor.is_open()) return;
      if (!ec) std::make_shared<HttpSession>(std::move(socket), ctx)->run();
      do_accept();
    });
  }

  // Change-driven fan-out: the StateBus listener (any writer's thread) posts one wake-up to the
  // fan-out strand; the strand sends at once unless the last fan-out was less than a period ago,
  // in which case the timer sends when the period is over (at most one state frame per period).
  void on_bus_change() {
    if (wake_pending.exchange(true)) return;
    net::post(timer.get_executor(), [this] {
      wake_pending = false;
      if (stopped) return;
      const auto now = std::chrono::steady_clock::now();
      if (now - last_fanout >= period()) {
        fan_out(now);
      } else if (!timer_armed) {
        timer_armed = true;
        timer.expires_at(last_fanout + period());
        timer.async_wait([this](beast::error_code ec) {
          timer_armed = false;
          if (!ec && !stopped) fan_out(std::chrono::steady_clock::now());
        });
      }
    });
  }

  std::chrono::steady_clock::duration period() const {
    return std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(1.0 / std::max(1.0, ctx.opts.ws_state_rate_hz)));
  }

  void fan_out(std::chrono::steady_clock::time_point now) {
    last_fanout = now;
    tick();
  }

  // Throttled fan-out: at most one state frame per period, increments of each series.
  void tick() {
    StateBus& bus = ctx.handlers.bus();
    const BusVersions v = bus.versions();
    if (v == last) return;
    if (v.state != last.state) ctx.broadcaster.send(state_frame(bus), "state", true);
    auto traj = [&](TrajectoryKind kind, std::uint64_t& seen, const char* name) {
      auto s = bus.trajectory_since(kind, seen, 2000);
      if (s.points.empty()) return;
      json pts = json::array();
      for (const auto& p : s.points) pts.push_back(api::to_json(p));
      seen = s.points.back().seq;
      ctx.broadcaster.send(std::make_shared<const std::string>(
                               json{{"type", "trajectory"}, {"kind", name}, {"points", pts},
                                    {"last_seq", seen}, {"truncated", s.truncated},
                                    {"revision", s.revision}}.dump()),
                           "trajectory", false);
    };
    if (v.map != last.map)
      if (auto f = map_frame(bus)) ctx.broadcaster.send(f, "map", true);
    if (v.trajectory != last.trajectory) traj(TrajectoryKind::kEstimated, seen_est, "estimated");
    if (v.ground_truth != last.ground_truth)
      traj(TrajectoryKind::kGroundTruth, seen_gt, "ground_truth");
    if (v.slip != last.slip) {
      auto s = bus.slip_since(seen_slip, 2000);
      if (!s.points.empty()) {
        json pts = json::array();
        for (const auto& p : s.points) {
          pts.push_back(api::to_json(p));
          // A change of the engine's slip flag is an event: start or end of a detected slip.
          if (p.slipping != slipping) {
            slipping = p.slipping;
            ctx.broadcaster.send(std::make_shared<const std::string>(
                                     json{{"type", "slip_event"}, {"state", slipping ? "start" : "end"},
                                          {"t", p.t.seconds()}, {"factor", p.factor}}.dump()),
                                 "events", false);
          }
        }
        seen_slip = s.points.back().seq;
        ctx.broadcaster.send(std::make_shared<const std::string>(
                                 json{{"type", "slip"}, {"points", pts}, {"last_seq", seen_slip},
                                      {"truncated", s.truncated}}.dump()),
                             "slip", false);
      }
    }
    // Loop closure: each correction is an event; the estimated trajectory was rewritten before
    // it was appended, so a client that re-reads on the event gets the corrected series.
    if (v.loop_events != last.loop_events) {
      auto s = bus.loop_events_since(seen_loops, 2000);
      for (const auto& e : s.points) {
        json j = api::to_json(e);
        j["type"] = "loop";
        ctx.broadcaster.send(std::make_shared<const std::string>(j.dump()), "events", false);
      }
      if (!s.points.empty()) seen_loops = s.points.back().seq;
    }
    // A series read cut short by max_points leaves `last` unchanged so the next tick continues.
    BusVersions next = v;
    if (seen_est < v.trajectory) next.trajectory = last.trajectory;
    if (seen_gt < v.ground_truth) next.ground_truth = last.ground_truth;
    if (seen_slip < v.slip) next.slip = last.slip;
    if (seen_loops < v.loop_events) next.loop_events = last.loop_events;
    last = next;
  }

  Context ctx;  // before ioc: sessions destroyed with the ioc still use it
  net::io_context ioc;
  tcp::acceptor acceptor;
  net::steady_timer timer;  // on the fan-out strand, with everything below
  bool timer_armed = false;
  std::chrono::steady_clock::time_point last_fanout{};
  std::atomic<bool> wake_pending{false};
  StateBus::Subscription subscription;
  BusVersions last;
  std::uint64_t seen_est = 0, seen_gt = 0, seen_slip = 0, seen_loops = 0;
  bool slipping = false;  // the slip flag of the last slip point fanned out
  std::atomic<bool> stopped{false};
};

Server::Server(ServerOptions options, ApiHandlers& handlers)
    : impl_(std::make_shared<Impl>(std::move(options), handlers)) {
  Impl& m = *impl_;
  beast::error_code ec;
  const auto address = net::ip::make_address(m.ctx.opts.host, ec);
  if (ec) throw std::runtime_error("server: bad listen host " + m.ctx.opts.host + ": " + ec.message());
  const tcp::endpoint ep(address, m.ctx.opts.port);
  m.acceptor.open(ep.protocol(), ec);
  if (!ec) m.acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) m.acceptor.bind(ep, ec);
  if (!ec) m.acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec)
    throw std::runtime_error("server: cannot listen on " + m.ctx.opts.host + ":" +
                             std::to_string(m.ctx.opts.port) + ": " + ec.message());
  m.ctx.port = m.acceptor.local_endpoint().port();
  // Goal events go to the "events" channel; skip the initial bus contents (clients read them by REST).
  m.last = handlers.bus().versions();
  m.seen_est = m.last.trajectory;
  m.seen_gt = m.last.ground_truth;
  m.seen_slip = m.last.slip;
  m.seen_loops = m.last.loop_events;
  handlers.set_goal_listener([&b = m.ctx.broadcaster](const api::Goal& g) {
    b.send(std::make_shared<const std::string>(json{{"type", "goal"}, {"goal", api::to_json(g)}}.dump()),
           "events", false);
  });
}

Server::~Server() {
  stop();
  impl_->ctx.handlers.set_goal_listener({});
}

void Server::run() {
  Impl& m = *impl_;
  if (m.stopped) return;
  m.do_accept();
  m.subscription = m.ctx.handlers.bus().subscribe([&m](const BusVersions&) { m.on_bus_change(); });
  m.on_bus_change();  // whatever changed before run()
  std::vector<std::thread> extra;
  for (int i = 1; i < m.ctx.opts.threads; ++i) extra.emplace_back([&m] { m.ioc.run(); });
  m.ioc.run();
  for (auto& t : extra) t.join();
}

void Server::stop() {
  Impl& m = *impl_;
  if (m.stopped.exchange(true)) return;
  m.subscription.reset();  // no listener call runs after this
  // Every handler stops; the acceptor, the timer and the sessions still open are closed and
  // destroyed with the Server (its io_context).
  m.ioc.stop();
}

std::uint16_t Server::port() const { return impl_->ctx.port; }

}  // namespace server::http
