robot_add_test(drive_integration_test SOURCES driver_node_test.cpp DEPS robot::drive robot::drive_sim)
target_compile_definitions(drive_integration_test PRIVATE DRIVE_SIM_BIN="$<TARGET_FILE:drive_sim>")
add_dependencies(drive_integration_test drive_sim)
