robot_add_test(slam_planes_test
  SOURCES plane_test.cpp plane_extractor_test.cpp manhattan_test.cpp sim_frames_test.cpp
  DEPS robot::slam_planes robot::sim_render)
