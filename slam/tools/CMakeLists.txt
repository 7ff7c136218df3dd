# CLI tools of the engine.
robot_add_executable(slam_eval
  SOURCES slam_eval.cpp
  DEPS robot::slam_eval robot::slam_io)

robot_add_executable(slam_run
  SOURCES slam_run.cpp
  DEPS robot::slam_io robot::slam_system robot::slam_core)

robot_add_executable(slip_eval
  SOURCES slip_eval.cpp
  DEPS robot::slam_eval robot::slam_io)
