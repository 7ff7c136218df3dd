# robot::drive: CANopen master, CiA 402, differential drive, safety; drive_cli.
robot_add_library(drive ALIAS drive
  SOURCES sdo.cpp pdo_layout.cpp canopen_master.cpp cia402_axis.cpp kinematics.cpp canopen_driver.cpp
  DEPS robot::drive_can robot::drive_protocol robot::api Threads::Threads)
robot_add_executable(drive_cli SOURCES drive_cli.cpp DEPS robot::drive)
