robot_add_test(slam_map_test
  SOURCES map_test.cpp
  DEPS robot::slam_map)
