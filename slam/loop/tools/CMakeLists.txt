# vocab_train: the vocabulary from dataset images (docs/loop.md).
robot_add_executable(vocab_train
  SOURCES vocab_train.cpp
  DEPS robot::slam_loop robot::slam_features robot::slam_io)
