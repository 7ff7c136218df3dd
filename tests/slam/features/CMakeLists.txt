robot_add_test(slam_features_test
  SOURCES
    gray_image_test.cpp
    orb_test.cpp
    matching_test.cpp
    lines_test.cpp
    backproject_test.cpp
  DEPS robot::slam_features opencv_core opencv_imgproc)
