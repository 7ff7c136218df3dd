# Tests across modules: what the daemon composes, without the daemon.
robot_add_test(integration_test SOURCES sim_drive_test.cpp DEPS robot::sim robot::drive robot::drive_sim)
