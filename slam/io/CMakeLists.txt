# Dataset I/O: TUM RGB-D (+ this project's wheeled-robot extension), EuRoC/ASL, trajectories.
# OpenCV (image codecs, sensor.yaml) is private: the public headers speak api::Image.
robot_add_library(slam_io ALIAS slam_io
  SOURCES
    text_table.cpp
    trajectory.cpp
    file_util.cpp
    sensor_files.cpp
    tum.cpp
    images.cpp
    calibration_file.cpp
    euroc.cpp
    dataset.cpp
    dataset_writer.cpp
  DEPS robot::api robot::slam_geometry
  PRIVATE_DEPS opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
