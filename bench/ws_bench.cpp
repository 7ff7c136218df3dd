// ws_bench: WebSocket fan-out latency of a running robotd (issue 6, "Performance": 50 clients at
// 30 Hz state, fan-out p99 <= 10 ms, one stalled client not affecting the others; teleop in to
// wheel command out p99 <= 5 ms). A measuring program, not a test. Results in bench/RESULTS.md.
//
// Usage: ws_bench ws://127.0.0.1:PORT/api/v1/stream TOKEN [--clients 50] [--seconds 10]
//                 [--stall-seconds 10] [--teleops 15]
//   (robotd's socket send buffer absorbs a stalled client's first few MB, ~2 min of state at
//   30 Hz, before its 64-message queue starts dropping: pass --stall-seconds 180 to reach that)
//
// Phases:
//   A. N clients authenticate and subscribe to "state"; each frame's receive time
//      (CLOCK_MONOTONIC) is recorded with its "version" and the state's "stamp".
//   B. One more client connects (SO_RCVBUF 4 KiB), subscribes and never reads again; the N
//      others go on being measured for the same duration.
//   C. A separate authenticated client sends teleop (0.3 m/s) from rest and times the first
//      state frame with command_source "teleop" and the first with velocity.linear_mps > 0.01.
// Figures per phase:
//   - spread: for each state version, last receive - first receive across the N clients (the
//     server-side fan-out spread; includes this process's own read scheduling).
//   - age: receive - data.stamp. robotd's stamp is the estimate's time on CLOCK_MONOTONIC
//     (drive::steady_now), i.e. the last sensor sample's time, so this is sensor-to-client
//     age including the up-to-33 ms wait for the 30 Hz fan-out tick, not pure fan-out.
//   - lag: per frame, receive - first receive of that version among the N clients.
#include <time.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <utility>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using WsStream = websocket::stream<beast::tcp_stream>;

namespace {

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Url {
  std::string host, port, path;
};

Url parse_url(const std::string& u) {
  const std::string prefix = "ws://";
  if (u.rfind(prefix, 0) != 0) throw std::invalid_argument("URL must start with ws://");
  const std::string rest = u.substr(prefix.size());
  const auto slash = rest.find('/');
  const std::string hostport = rest.substr(0, slash);
  Url r;
  r.path = slash == std::string::npos ? "/api/v1/stream" : rest.substr(slash);
  const auto colon = hostport.rfind(':');
  if (colon == std::string::npos) throw std::invalid_argument("URL needs host:port");
  r.host = hostport.substr(0, colon);
  r.port = hostport.substr(colon + 1);
  return r;
}

bool find_number(const std::string& s, const char* key, double& out) {
  const auto p = s.find(key);
  if (p == std::string::npos) return false;
  out = std::strtod(s.c_str() + p + std::strlen(key), nullptr);
  return true;
}

bool find_nested_number(const std::string& s, const char* outer, const char* key, double& out) {
  const auto p = s.find(outer);
  if (p == std::string::npos) return false;
  return find_number(s.substr(p), key, out);
}

std::string read_text(WsStream& ws) {
  beast::flat_buffer buf;
  ws.read(buf);
  return beast::buffers_to_string(buf.data());
}

// Connects, upgrades, authenticates and subscribes to state. rcvbuf > 0 shrinks the socket's
// receive buffer first (the stalled client), so the server's queue fills quickly.
void open_session(WsStream& ws, const tcp::endpoint& ep, const Url& url, const std::string& token,
                  int rcvbuf) {
  auto& sock = beast::get_lowest_layer(ws).socket();
  sock.open(ep.protocol());
  if (rcvbuf > 0) sock.set_option(asio::socket_base::receive_buffer_size(rcvbuf));
  sock.set_option(tcp::no_delay(true));
  sock.connect(ep);
  ws.handshake(url.host + ":" + url.port, url.path);
  ws.write(asio::buffer(std::string(R"({"type":"auth","token":")") + token + R"("})"));
  const std::string reply = read_text(ws);
  if (reply.find("auth_ok") == std::string::npos)
    throw std::runtime_error("auth failed: " + reply);
  ws.write(asio::buffer(std::string(R"({"type":"subscribe","channels":["state"]})")));
}

std::string http_get(const tcp::endpoint& ep, const Url& url, const std::string& target) {
  asio::io_context io;
  beast::tcp_stream s(io);
  s.connect(ep);
  http::request<http::empty_body> req{http::verb::get, target, 11};
  req.set(http::field::host, url.host + ":" + url.port);
  http::write(s, req);
  beast::flat_buffer buf;
  http::response<http::string_body> res;
  http::read(s, buf, res);
  beast::error_code ec;
  s.socket().shutdown(tcp::socket::shutdown_both, ec);
  return res.body();
}

double metric(const std::string& metrics, const std::string& name) {
  std::size_t p = 0;
  while ((p = metrics.find(name, p)) != std::string::npos) {
    const bool line_start = p == 0 || metrics[p - 1] == '\n';
    const char next = p + name.size() < metrics.size() ? metrics[p + name.size()] : '\0';
    if (line_start && (next == ' ' || next == '{')) {
      const auto sp = metrics.find(' ', p);
      return std::strtod(metrics.c_str() + sp + 1, nullptr);
    }
    p += name.size();
  }
  return -1.0;
}

struct Sample {
  int client = 0;
  std::int64_t version = 0;
  std::int64_t recv_ns = 0;
  double stamp_s = 0.0;
};

struct Client {
  explicit Client(asio::io_context& io) : ws(io) {}
  WsStream ws;
  beast::flat_buffer buf;
};

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p / 100.0 * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

void print_dist(const char* what, const std::vector<double>& v) {
  std::printf("  %-48s n=%-6zu p50 %8.3f ms  p99 %8.3f ms  max %8.3f ms\n", what, v.size(),
              pct(v, 50), pct(v, 99), v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()));
}

void report(const char* phase, const std::vector<Sample>& samples, std::int64_t from_ns,
            std::int64_t to_ns, int clients) {
  std::map<std::int64_t, std::vector<const Sample*>> by_version;
  std::vector<double> age;
  for (const auto& s : samples) {
    if (s.recv_ns < from_ns || s.recv_ns >= to_ns) continue;
    by_version[s.version].push_back(&s);
    age.push_back(static_cast<double>(s.recv_ns) / 1e6 - s.stamp_s * 1e3);
  }
  std::vector<double> spread, lag;
  std::size_t complete = 0;
  for (const auto& [version, v] : by_version) {
    std::int64_t lo = v.front()->recv_ns, hi = lo;
    for (const auto* s : v) lo = std::min(lo, s->recv_ns), hi = std::max(hi, s->recv_ns);
    for (const auto* s : v) lag.push_back(static_cast<double>(s->recv_ns - lo) / 1e6);
    if (static_cast<int>(v.size()) == clients) {
      ++complete;
      spread.push_back(static_cast<double>(hi - lo) / 1e6);
    }
  }
  const double secs = static_cast<double>(to_ns - from_ns) / 1e9;
  std::printf("%s: %zu frames over %.1f s, %zu versions (%zu received by all %d clients, %.1f "
              "versions/s)\n",
              phase, age.size(), secs, by_version.size(), complete, clients,
              static_cast<double>(by_version.size()) / secs);
  print_dist("spread (last - first client, per version)", spread);
  print_dist("lag (receive - first client's receive)", lag);
  const bool same_clock = !age.empty() && std::abs(pct(age, 50)) < 10'000.0;
  if (same_clock) print_dist("age (receive - data.stamp, CLOCK_MONOTONIC)", age);
  else std::printf("  age: stamp not on this process's CLOCK_MONOTONIC; not reported\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr,
                 "usage: ws_bench ws://HOST:PORT/api/v1/stream TOKEN [--clients N] [--seconds S] "
                 "[--stall-seconds S] [--teleops K]\n");
    return 2;
  }
  try {
    const Url url = parse_url(argv[1]);
    const std::string token = argv[2];
    int n_clients = 50, seconds = 10, stall_seconds = 10, teleops = 15;
    for (int i = 3; i + 1 < argc; i += 2) {
      const std::string a = argv[i];
      const int v = std::atoi(argv[i + 1]);
      if (a == "--clients") n_clients = v;
      else if (a == "--seconds") seconds = v;
      else if (a == "--stall-seconds") stall_seconds = v;
      else if (a == "--teleops") teleops = v;
      else throw std::invalid_argument("unknown option " + a);
    }

    asio::io_context io;
    tcp::resolver resolver(io);
    const tcp::endpoint ep = *resolver.resolve(url.host, url.port).begin();

    std::vector<std::unique_ptr<Client>> clients;
    for (int i = 0; i < n_clients; ++i) {
      clients.push_back(std::make_unique<Client>(io));
      open_session(clients.back()->ws, ep, url, token, 0);
    }
    std::printf("ws_bench: %d clients connected to %s:%s%s\n", n_clients, url.host.c_str(),
                url.port.c_str(), url.path.c_str());

    std::vector<Sample> samples;
    samples.reserve(static_cast<std::size_t>(n_clients) * 35 * static_cast<std::size_t>(seconds) * 2 + 1024);
    std::atomic<bool> running{true};
    std::function<void(int)> arm = [&](int i) {
      Client& c = *clients[static_cast<std::size_t>(i)];
      c.ws.async_read(c.buf, [&, i](beast::error_code ec, std::size_t) {
        const std::int64_t t = mono_ns();
        if (ec) {
          if (ec == asio::error::operation_aborted || !running) return;
          std::fprintf(stderr, "ws_bench: client %d: %s\n", i, ec.message().c_str());
          return;
        }
        Client& cl = *clients[static_cast<std::size_t>(i)];
        const std::string msg = beast::buffers_to_string(cl.buf.data());
        cl.buf.consume(cl.buf.size());
        double version = 0, stamp = 0;
        if (msg.find(R"("type":"state")") != std::string::npos &&
            find_number(msg, R"("version":)", version) && find_number(msg, R"("stamp":)", stamp))
          samples.push_back({i, static_cast<std::int64_t>(version), t, stamp});
        if (running) arm(i);
      });
    };
    for (int i = 0; i < n_clients; ++i) arm(i);

    const std::string m0 = http_get(ep, url, "/api/v1/metrics");

    // Phase A: N readers. The first second is warm-up.
    const std::int64_t a0 = mono_ns();
    io.run_for(std::chrono::seconds(seconds + 1));
    const std::int64_t a1 = mono_ns();

    // Phase B: one stalled client joins (connected from another thread while the N go on being
    // read), then the N are measured for as long again.
    std::atomic<std::int64_t> stalled_ready{0};
    asio::io_context stall_io;
    WsStream stalled(stall_io);
    std::thread stall_thread([&] {
      open_session(stalled, ep, url, token, 4096);
      stalled_ready = mono_ns();
    });
    io.run_for(std::chrono::seconds(stall_seconds + 2));
    stall_thread.join();
    const std::int64_t b1 = mono_ns();
    const std::string m1 = http_get(ep, url, "/api/v1/metrics");

    report("phase A (50 readers)", samples, a0 + 1'000'000'000, a1, n_clients);
    report("phase B (50 readers + 1 stalled)", samples, stalled_ready + 1'000'000'000, b1,
           n_clients);
    const char* dropped = "robotd_ws_dropped_frames_total";
    std::printf("  %s: %.0f before phase A, %.0f after phase B; robotd_ws_clients %.0f\n", dropped,
                metric(m0, dropped), metric(m1, dropped), metric(m1, "robotd_ws_clients"));

    running = false;
    for (auto& c : clients) {
      beast::error_code ec;
      beast::get_lowest_layer(c->ws).socket().close(ec);
    }
    io.run_for(std::chrono::milliseconds(200));
    {
      beast::error_code ec;
      beast::get_lowest_layer(stalled).socket().close(ec);
    }

    // Phase C: teleop in -> state out.
    asio::io_context tio;
    WsStream tws(tio);
    open_session(tws, ep, url, token, 0);
    std::vector<double> to_source, to_velocity;
    for (int k = 0; k < teleops; ++k) {
      // Wait for rest: command_source "none" and |v| < 0.01 (teleop's deadman is 0.5 s).
      const std::int64_t deadline = mono_ns() + 5'000'000'000;
      for (;;) {
        const std::string msg = read_text(tws);
        double v = 1.0;
        if (msg.find(R"("command_source":"none")") != std::string::npos &&
            find_nested_number(msg, R"("velocity":)", R"("linear_mps":)", v) && std::abs(v) < 0.01)
          break;
        if (mono_ns() > deadline) throw std::runtime_error("robot never came to rest");
      }
      const std::int64_t t0 = mono_ns();
      tws.write(asio::buffer(std::string(R"({"type":"teleop","linear_mps":0.3,"angular_radps":0.0})")));
      std::int64_t t_source = 0, t_vel = 0;
      while (t_source == 0 || t_vel == 0) {
        const std::string msg = read_text(tws);
        const std::int64_t t = mono_ns();
        if (msg.find(R"("type":"error")") != std::string::npos)
          throw std::runtime_error("teleop refused: " + msg);
        if (msg.find(R"("type":"state")") == std::string::npos) continue;
        if (t_source == 0 && msg.find(R"("command_source":"teleop")") != std::string::npos)
          t_source = t;
        double v = 0.0;
        if (t_vel == 0 && find_nested_number(msg, R"("velocity":)", R"("linear_mps":)", v) && v > 0.01)
          t_vel = t;
        if (t - t0 > 3'000'000'000) throw std::runtime_error("no reaction to teleop in 3 s");
      }
      to_source.push_back(static_cast<double>(t_source - t0) / 1e6);
      to_velocity.push_back(static_cast<double>(t_vel - t0) / 1e6);
    }
    std::printf("phase C (teleop 0.3 m/s from rest, %d trials, one client, state at 30 Hz):\n",
                teleops);
    print_dist("send -> first state with command_source teleop", to_source);
    print_dist("send -> first state with velocity.linear_mps > 0.01", to_velocity);
    std::printf("  (resolution: the 30 Hz state tick, ~33 ms; the arbiter's hand-off itself is "
                "not visible over the socket)\n");
    beast::error_code ec;
    tws.close(websocket::close_code::normal, ec);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ws_bench: %s\n", e.what());
    return 1;
  }
}
