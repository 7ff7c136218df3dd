robot_add_test(sim_render_test
  SOURCES texture_test.cpp scene_test.cpp renderer_test.cpp worlds_test.cpp
  DEPS robot::sim_render opencv_core opencv_imgproc)
