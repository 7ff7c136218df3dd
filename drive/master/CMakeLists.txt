# robot::drive: CANopen master, CiA 402, differential drive, safety; drive_cli.
robot_add_library(drive ALIAS drive
  SOURCES sdo.cpp pdo_layout.cpp canopen_master.cpp cia402_axis.cpp kinematics.cpp canopen_driver.cpp
  DEPS robot::drive_can robot::drive_protocol robot::api Threads::Threads)
robot_add_executable(drive_cli SOURCES drive_cli.cpp DEPS robot::drive)
# robot::drive_testing: the scripted fake node for the tests and the bench (#include "testing/fake_node.hpp").
add_library(drive_testing INTERFACE)
add_library(robot::drive_testing ALIAS drive_testing)
target_include_directories(drive_testing INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(drive_testing INTERFACE robot::drive_can robot::drive_protocol)
