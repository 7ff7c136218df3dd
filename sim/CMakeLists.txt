# The simulated world. sim_render: scene + RGB-D renderer; sim: robot, sensors, world loop,
# scenarios, recording; simgen: the command-line recorder.
add_subdirectory(render)

robot_add_library(sim ALIAS sim
  SOURCES src/diff_drive.cpp src/sensors.cpp src/path.cpp src/path_builder.cpp src/world.cpp
          src/scenario.cpp src/recorder.cpp src/live_world.cpp
  DEPS robot::api robot::slam_geometry robot::sim_render Eigen3::Eigen Threads::Threads
  PRIVATE_DEPS robot::slam_io opencv_core opencv_imgproc opencv_imgcodecs)

robot_add_executable(simgen SOURCES tools/simgen.cpp DEPS robot::sim robot::slam_io)
