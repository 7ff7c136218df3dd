robot_add_library(drive_can ALIAS drive_can
  SOURCES can_bus.cpp virtual_bus.cpp
  DEPS robot::api Threads::Threads)
