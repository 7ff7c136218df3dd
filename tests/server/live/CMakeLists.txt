# Live sensor input (issue 11): the Cyclone-free parts (encodings, pairing, clock, health), the
# ros2 source over real Cyclone participants on loopback and the v4l2 source's error paths.
robot_add_test(server_live_test SOURCES image_encoding_test.cpp pairing_clock_test.cpp DEPS robot::server_live)

robot_add_test(server_live_dds_test SOURCES ros2_source_test.cpp v4l2_source_test.cpp
  DEPS robot::server_live robot::server_live_publisher robot::server_dds)
target_compile_definitions(server_live_dds_test PRIVATE
  ROBOT_DDS_LOOPBACK_XML="${PROJECT_SOURCE_DIR}/server/dds/cyclonedds-loopback.xml")

