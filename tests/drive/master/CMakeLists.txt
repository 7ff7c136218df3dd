robot_add_test(drive_test
  SOURCES sdo_test.cpp kinematics_test.cpp cia402_axis_test.cpp driver_test.cpp
  DEPS robot::drive)
# drive/master/testing/fake_node.hpp
target_include_directories(drive_test PRIVATE ${PROJECT_SOURCE_DIR})
