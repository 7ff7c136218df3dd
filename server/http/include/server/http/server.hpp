#pragma once
/// @file
/// server::http::Server: the Boost.Beast HTTP/WebSocket front of ApiHandlers, in the shape of
/// Beast's chat-multi / advanced-server examples (listener, http_session, websocket_session, a
/// broadcaster holding weak_ptrs, a strand per connection). No Beast/Asio in this header.
///
/// Usage (daemon):
///   server::http::ApiHandlers handlers(handler_options, bus, arbiter);
///   server::http::Server server(server_options, handlers);  // binds; throws on failure
///   std::cout << "listening on port " << server.port();
///   std::thread t([&] { server.run(); });                   // blocks until stop()
///   ... server.stop(); t.join();

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "server/http/handlers.hpp"

namespace server::http {

/// Construction options (defaults on the fields).
struct ServerOptions {
  /// Listen address. (default: 127.0.0.1)
  std::string host = "127.0.0.1";
  /// Listen port; 0 picks a free one (see Server::port()). (default: 8080)
  std::uint16_t port = 8080;
  /// Folder of static files (the dashboard) served for paths outside /api/; "/" -> index.html.
  /// Empty: those paths are 404. Paths containing ".." are refused (400).
  std::string doc_root;
  /// io_context threads run() uses (run()'s own thread included). (default: 1)
  int threads = 1;
  /// An HTTP connection idle (or a request in progress) this long is closed. (default: 30 s)
  std::chrono::seconds http_idle_timeout{30};
  /// WebSocket: outgoing messages queued per session at most; when full, the oldest state frame
  /// is dropped (counted in robotd_ws_dropped_frames_total). (default: 64)
  std::size_t ws_queue_limit = 64;
  /// WebSocket: largest client message (bytes). (default: 16 KiB)
  std::size_t ws_max_message_bytes = 16 * 1024;
  /// WebSocket: client messages per second above which the session is closed with
  /// "policy violation" (counted as too_many_requests). (default: 100)
  int ws_max_messages_per_s = 100;
  /// WebSocket: state frames per second at most. (default: 30)
  double ws_state_rate_hz = 30.0;
};

class Server {
 public:
  /// Opens, binds and listens (throws std::runtime_error on failure); serves nothing until run().
  /// `handlers` must outlive the server.
  Server(ServerOptions options, ApiHandlers& handlers);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Serves until stop(); runs options.threads threads (the caller's included). Once.
  void run();
  /// Thread-safe, idempotent: every handler stops and run() returns; the listener and the open
  /// sessions are closed when the Server is destroyed. Join run()'s thread before destroying.
  void stop();
  /// The bound port (the real one when options.port was 0).
  std::uint16_t port() const;

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace server::http
