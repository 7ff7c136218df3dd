# The simulated world. sim_render: scene + RGB-D renderer; sim: robot, sensors, world loop.
add_subdirectory(render)

robot_add_library(sim ALIAS sim
  SOURCES src/diff_drive.cpp src/sensors.cpp src/path.cpp src/world.cpp
  DEPS robot::api robot::slam_geometry Eigen3::Eigen)
