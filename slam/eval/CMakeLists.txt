# The trajectory evaluator: ATE and RPE as the TUM benchmark defines them, reports, SVG plots.
# Target slam_eval_lib (alias robot::slam_eval): the name slam_eval is the CLI's.
robot_add_library(slam_eval_lib ALIAS slam_eval
  SOURCES association.cpp statistics.cpp ate.cpp rpe.cpp evaluation.cpp plot.cpp slip.cpp
  DEPS robot::api robot::slam_geometry Eigen3::Eigen
  PRIVATE_DEPS robot::slam_io nlohmann_json::nlohmann_json)
