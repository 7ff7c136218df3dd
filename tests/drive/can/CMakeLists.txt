# udp_echo_node: a separate process on the far end of a UDP tunnel, for the two-process test.
robot_add_executable(drive_can_udp_echo_node SOURCES udp_echo_node.cpp DEPS robot::drive_can)

robot_add_test(drive_can_test
  SOURCES virtual_bus_test.cpp udp_tunnel_test.cpp candump_log_test.cpp logging_bus_test.cpp
          socketcan_bus_test.cpp
  DEPS robot::drive_can)
add_dependencies(drive_can_test drive_can_udp_echo_node)
target_compile_definitions(drive_can_test PRIVATE
  UDP_ECHO_NODE_PATH="$<TARGET_FILE:drive_can_udp_echo_node>")
