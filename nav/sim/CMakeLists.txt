# The navigator in closed loop with the simulator (nav_bench, the integration test).
robot_add_library(nav_sim ALIAS nav_sim
  SOURCES closed_loop.cpp
  DEPS robot::nav robot::api
  PRIVATE_DEPS robot::sim robot::sim_render robot::slam_odometry robot::slam_geometry)
