# server_http: REST handlers (socket-free, handlers.cpp) and the Beast HTTP/WebSocket server
# (server.cpp: the only file including Boost.Beast/Asio).
robot_add_library(server_http ALIAS server_http
  SOURCES handlers.cpp server.cpp
  DEPS robot::server_core robot::api Threads::Threads
  PRIVATE_DEPS Boost::headers nlohmann_json::nlohmann_json)
