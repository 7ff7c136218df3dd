# Loop closure (paper section 3.2): the ORB bag-of-words vocabulary and its file, the keyframe
# database, loop detection with PnP verification, the 4-DoF pose graph, the loop closer that
# runs them for a pipeline on its own thread, and the map file. Ceres and OpenCV are
# private: the public headers speak Eigen, api and slam_map.
robot_add_library(slam_loop ALIAS slam_loop
  SOURCES vocabulary.cpp vocabulary_file.cpp keyframe_database.cpp loop_detector.cpp pose_graph.cpp
          loop_closer.cpp map_file.cpp depth_icp.cpp geometric_loop_detector.cpp floor_texture.cpp
  DEPS robot::api robot::slam_map robot::slam_core Eigen3::Eigen
  PRIVATE_DEPS robot::slam_features robot::slam_geometry Ceres::ceres opencv_core opencv_imgproc opencv_video opencv_calib3d)
# The vocabulary shipped with the project (trained by vocab_train, docs/loop.md).
target_compile_definitions(slam_loop PRIVATE
  ROBOT_DEFAULT_VOCABULARY="${PROJECT_SOURCE_DIR}/data/vocab/orb_vocab.bin")

add_subdirectory(tools)

# Keyframes from a recorded dataset (ORB + depth + true pose), for slam_loop's tests and benches.
robot_add_library(slam_loop_testing ALIAS slam_loop_testing
  SOURCES testing/dataset_keyframes.cpp
  DEPS robot::slam_loop robot::api
  PRIVATE_DEPS robot::slam_features robot::slam_io robot::slam_geometry)
target_include_directories(slam_loop_testing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/testing/include)
