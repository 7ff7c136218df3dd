# Loop closure (paper section 3.2): the ORB bag-of-words vocabulary and its file, the keyframe
# database, the 4-DoF pose graph. Ceres is private: the public headers speak Eigen and slam_map.
robot_add_library(slam_loop ALIAS slam_loop
  SOURCES vocabulary.cpp vocabulary_file.cpp keyframe_database.cpp pose_graph.cpp
  DEPS robot::api robot::slam_map Eigen3::Eigen
  PRIVATE_DEPS Ceres::ceres)
# The vocabulary shipped with the project (trained by vocab_train, docs/loop.md).
target_compile_definitions(slam_loop PRIVATE
  ROBOT_DEFAULT_VOCABULARY="${PROJECT_SOURCE_DIR}/data/vocab/orb_vocab.bin")

add_subdirectory(tools)
