robot_add_test(drive_test
  SOURCES sdo_test.cpp kinematics_test.cpp cia402_axis_test.cpp driver_test.cpp
  DEPS robot::drive robot::drive_testing)
