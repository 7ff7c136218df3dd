# The OMFF-SLAM map: keyframes, map points/lines/planes, covisibility, culling.
robot_add_library(slam_map ALIAS slam_map
  SOURCES map.cpp
  DEPS robot::api Eigen3::Eigen)
