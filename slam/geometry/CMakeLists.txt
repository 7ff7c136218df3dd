robot_add_library(slam_geometry ALIAS slam_geometry
  SOURCES so3.cpp se3.cpp alignment.cpp camera.cpp
  DEPS robot::api Eigen3::Eigen)
