robot_add_test(drive_can_test SOURCES virtual_bus_test.cpp DEPS robot::drive_can)
