# slam::create_system: the facade that builds the pipeline a caller names.
robot_add_library(slam_system ALIAS slam_system
  SOURCES system.cpp odometry_system.cpp
  DEPS robot::slam_core robot::api
  PRIVATE_DEPS robot::slam_odometry robot::slam_geometry robot::slam_vio robot::slam_rgbd)
