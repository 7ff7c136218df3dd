robot_add_test(slam_odometry_test
  SOURCES encoder_twist_test.cpp slip_detector_test.cpp wheel_odometry_test.cpp
  DEPS robot::slam_odometry robot::sim)
