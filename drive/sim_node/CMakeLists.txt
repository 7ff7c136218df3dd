# robot::drive_sim: the simulated CiA 402 node (library) and drive_sim (a standalone process
# running one or two nodes on a CAN transport).
robot_add_library(drive_sim_node ALIAS drive_sim
  SOURCES cia402_node.cpp object_dictionary.cpp
  DEPS robot::drive_can robot::drive_protocol robot::api Threads::Threads)

robot_add_executable(drive_sim SOURCES drive_sim_main.cpp DEPS robot::drive_sim)
