robot_add_test(slam_io_test
  SOURCES
    text_table_test.cpp
    trajectory_test.cpp
    tum_test.cpp
    images_test.cpp
    sensor_files_test.cpp
    euroc_test.cpp
    dataset_player_test.cpp
    dataset_writer_test.cpp
  DEPS robot::slam_io opencv_core opencv_imgcodecs)
