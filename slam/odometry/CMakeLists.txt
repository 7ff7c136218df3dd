robot_add_library(slam_odometry ALIAS slam_odometry
  SOURCES wheel_odometry.cpp
  DEPS robot::api Eigen3::Eigen)
