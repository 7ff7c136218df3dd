robot_add_test(slam_vio_test
  SOURCES preintegration_test.cpp factors_test.cpp initializer_test.cpp
  DEPS robot::slam_vio Ceres::ceres)
# The factor, marginalization and initializer tests reach the library's internal headers.
target_include_directories(slam_vio_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../../slam/vio)

# The pipeline end to end, on a sequence the sim library records in the test.
robot_add_test(ims_system_test
  SOURCES ims_system_test.cpp
  DEPS robot::slam_vio robot::slam_io robot::slam_eval robot::sim)
