robot_add_test(server_daemon_test SOURCES config_test.cpp daemon_test.cpp DEPS robot::server_daemon robot::server_daemon_testing)
target_compile_definitions(server_daemon_test PRIVATE ROBOT_DOCS_DIR="${PROJECT_SOURCE_DIR}/docs")

# docker/Dockerfile's runtime stage installs the packages scripts/runtime-packages names for robotd
# and dds_play: every library they link must be found and belong to a Debian package.
add_test(NAME RuntimePackages.EveryLibraryRobotdAndDdsPlayLinkBelongsToAPackage
  COMMAND ${PROJECT_SOURCE_DIR}/scripts/runtime-packages $<TARGET_FILE:robotd> $<TARGET_FILE:dds_play>)
# Loop corrections through the daemon, the REST server and a WebSocket client on loopback.
robot_add_test(server_daemon_loop_test SOURCES daemon_loop_test.cpp
  DEPS robot::server_daemon_testing robot::server_http Boost::headers nlohmann_json::nlohmann_json)
