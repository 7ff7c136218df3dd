robot_add_test(slam_klt_test
  SOURCES tracker_test.cpp
  DEPS robot::slam_klt robot::slam_geometry)
