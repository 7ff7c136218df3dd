robot_add_test(api_test SOURCES time_test.cpp calibration_json_test.cpp messages_json_test.cpp DEPS robot::api)
