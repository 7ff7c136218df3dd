# CLI tools of the engine.
robot_add_executable(slam_eval
  SOURCES slam_eval.cpp
  DEPS robot::slam_eval robot::slam_io)
