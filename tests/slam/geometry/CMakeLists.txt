robot_add_test(slam_geometry_test
  SOURCES so3_test.cpp se3_test.cpp alignment_test.cpp camera_test.cpp
  DEPS robot::slam_geometry)
