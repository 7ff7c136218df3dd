robot_add_test(server_http_test SOURCES handlers_test.cpp server_test.cpp
  DEPS robot::server_http Boost::headers nlohmann_json::nlohmann_json)
target_compile_definitions(server_http_test PRIVATE ROBOT_OPENAPI_PATH="${PROJECT_SOURCE_DIR}/api/openapi.yaml")
