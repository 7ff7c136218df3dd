robot_add_test(drive_sim_node_test SOURCES cia402_node_test.cpp DEPS robot::drive_sim)
