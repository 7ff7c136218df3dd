robot_add_library(slam_odometry ALIAS slam_odometry
  SOURCES wheel_odometry.cpp encoder_twist.cpp slip_detector.cpp
  DEPS robot::api robot::slam_core Eigen3::Eigen)
