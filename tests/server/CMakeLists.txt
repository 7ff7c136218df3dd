robot_add_test(server_core_test SOURCES state_bus_test.cpp command_arbiter_test.cpp DEPS robot::server_core)
add_subdirectory(http)
add_subdirectory(daemon)
add_subdirectory(dds)
