robot_add_library(drive_can ALIAS drive_can
  SOURCES can_bus.cpp virtual_bus.cpp socketcan_bus.cpp udp_tunnel.cpp candump_log.cpp
          internal/poll_thread.cpp
  DEPS robot::api Threads::Threads)
# internal/ holds headers private to this library (the receive thread of the socket transports).
target_include_directories(drive_can PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
