# server_core: the StateBus and the CommandArbiter, free of Boost/Beast and DDS so the engine,
# nav and every adapter can link it. The HTTP/WebSocket server (issue 6) and the DDS bridge
# (issue 8, server/dds) come as separate libraries on top.
robot_add_library(server_core ALIAS server_core
  SOURCES core/state_bus.cpp core/command_arbiter.cpp
  DEPS robot::api Threads::Threads)
target_include_directories(server_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core/include)
add_subdirectory(http)
add_subdirectory(dds)
add_subdirectory(live)
add_subdirectory(daemon)
