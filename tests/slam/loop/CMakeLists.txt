robot_add_test(slam_loop_test
  SOURCES vocabulary_test.cpp keyframe_database_test.cpp pose_graph_test.cpp loop_detector_test.cpp loop_closer_test.cpp
          essential_test.cpp depth_icp_test.cpp floor_texture_test.cpp
  DEPS robot::slam_loop robot::slam_loop_testing robot::sim)
