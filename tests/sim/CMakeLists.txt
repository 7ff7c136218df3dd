add_subdirectory(render)
robot_add_test(sim_test
  SOURCES world/diff_drive_test.cpp world/sensors_test.cpp world/path_test.cpp world/world_test.cpp
          world/scenario_test.cpp
  DEPS robot::sim robot::slam_odometry robot::slam_io)
