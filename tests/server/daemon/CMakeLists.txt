robot_add_test(server_daemon_test SOURCES config_test.cpp daemon_test.cpp DEPS robot::server_daemon)
target_compile_definitions(server_daemon_test PRIVATE ROBOT_DOCS_DIR="${PROJECT_SOURCE_DIR}/docs")
