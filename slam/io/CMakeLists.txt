robot_add_library(slam_io ALIAS slam_io
  SOURCES text_table.cpp trajectory.cpp
  DEPS robot::api robot::slam_geometry)
