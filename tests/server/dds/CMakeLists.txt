# DDS bridge tests (issue 8): real Cyclone participants on the loopback interface
# (server/dds/cyclonedds-loopback.xml), each test process on a domain id of its own.
robot_add_test(server_dds_test SOURCES bridge_test.cpp
  DEPS robot::server_dds robot::server_dds_types robot::server_core)
target_compile_definitions(server_dds_test PRIVATE
  ROBOT_DDS_LOOPBACK_XML="${PROJECT_SOURCE_DIR}/server/dds/cyclonedds-loopback.xml")

# Across processes: robotd (simulation) and dds_echo started by the test; robotd's dds config.
robot_add_test(server_dds_robotd_test SOURCES robotd_dds_test.cpp dds_config_test.cpp
  DEPS robot::server_dds robot::server_dds_types robot::server_daemon)
target_compile_definitions(server_dds_robotd_test PRIVATE
  ROBOT_DDS_LOOPBACK_XML="${PROJECT_SOURCE_DIR}/server/dds/cyclonedds-loopback.xml"
  ROBOTD_BIN="$<TARGET_FILE:robotd>" DDS_ECHO_BIN="$<TARGET_FILE:dds_echo>")
add_dependencies(server_dds_robotd_test robotd dds_echo)
