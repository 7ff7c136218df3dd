robot_add_test(slam_klt_test
  SOURCES tracker_test.cpp harris_test.cpp
  DEPS robot::slam_klt robot::slam_geometry opencv_core opencv_imgproc)
# harris_test checks an internal of slam_klt (slam/klt/harris.hpp).
target_include_directories(slam_klt_test PRIVATE ${PROJECT_SOURCE_DIR}/slam/klt)
