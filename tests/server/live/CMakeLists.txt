# Live sensor input (issue 11): the Cyclone-free parts (encodings, pairing, clock, health), the
# ros2 source over real Cyclone participants on loopback, the v4l2 source's error paths, and the
# end-to-end run (dds_play -> robotd's ros2 source vs the dataset source).
robot_add_test(server_live_test SOURCES allocator_test.cpp image_encoding_test.cpp pairing_clock_test.cpp stamp_gaps_test.cpp DEPS robot::server_live)

robot_add_test(server_live_dds_test SOURCES ros2_source_test.cpp v4l2_source_test.cpp
  DEPS robot::server_live robot::server_live_publisher robot::server_dds)
target_compile_definitions(server_live_dds_test PRIVATE
  ROBOT_DDS_LOOPBACK_XML="${PROJECT_SOURCE_DIR}/server/dds/cyclonedds-loopback.xml")

# End to end: the dds_play binary publishes, robotd's Daemon (ros2 source, OMFF) tracks.
robot_add_test(server_live_e2e_test SOURCES ros2_e2e_test.cpp
  DEPS robot::server_daemon robot::sim robot::slam_eval)
target_compile_definitions(server_live_e2e_test PRIVATE
  ROBOT_DDS_LOOPBACK_XML="${PROJECT_SOURCE_DIR}/server/dds/cyclonedds-loopback.xml"
  DDS_PLAY_BIN="$<TARGET_FILE:dds_play>")
add_dependencies(server_live_e2e_test dds_play)

# A stopped stream stops navigation: robotd (ros2 source, udp drive to drive_sim), dds_play.
robot_add_test(server_live_nav_test SOURCES ros2_nav_stop_test.cpp
  DEPS robot::server_daemon robot::sim robot::drive)
target_compile_definitions(server_live_nav_test PRIVATE
  ROBOT_DDS_LOOPBACK_XML="${PROJECT_SOURCE_DIR}/server/dds/cyclonedds-loopback.xml"
  DDS_PLAY_BIN="$<TARGET_FILE:dds_play>" DRIVE_SIM_BIN="$<TARGET_FILE:drive_sim>")
add_dependencies(server_live_nav_test dds_play drive_sim)
