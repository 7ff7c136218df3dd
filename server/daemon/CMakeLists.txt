# server_daemon: robotd's configuration (strict JSON, documented in docs/config.md) and its
# composition root (source, drive, estimator, StateBus, CommandArbiter, threads). No HTTP here:
# server/http plugs in through Daemon::state_bus(), arbiter(), reset_slam() and the api config.
robot_add_library(server_daemon ALIAS server_daemon
  SOURCES config.cpp logger.cpp daemon.cpp slam_runner.cpp
  DEPS robot::server_core robot::api robot::drive robot::drive_sim robot::sim robot::slam_io
       robot::slam_odometry robot::slam_system robot::nav Threads::Threads
  PRIVATE_DEPS nlohmann_json::nlohmann_json robot::server_dds robot::server_live)
target_compile_definitions(server_daemon PRIVATE
  ROBOTD_DEFAULT_DOC_ROOT="${PROJECT_SOURCE_DIR}/web"
  ROBOTD_VERSION="${PROJECT_VERSION}")

robot_add_executable(robotd SOURCES robotd_main.cpp DEPS robot::server_daemon robot::server_http robot::server_dds)
target_compile_definitions(robotd PRIVATE ROBOTD_OPENAPI_PATH="${PROJECT_SOURCE_DIR}/api/openapi.yaml")

# Test seams of the daemon (header-only): LoopInjector puts loop corrections into the SLAM path;
# ScriptedPipelines stands in for the pipeline with estimates a test emits by hand.
add_library(server_daemon_testing INTERFACE)
add_library(robot::server_daemon_testing ALIAS server_daemon_testing)
target_include_directories(server_daemon_testing INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/testing/include)
target_link_libraries(server_daemon_testing INTERFACE robot::server_daemon)
