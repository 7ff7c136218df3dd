# The engine's shared vocabulary: the slam::System interface every pipeline implements, the
# Estimate it emits, and the run statistics slam_run writes.
robot_add_library(slam_core ALIAS slam_core
  SOURCES system.cpp run_stats.cpp
  DEPS robot::api Eigen3::Eigen
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
