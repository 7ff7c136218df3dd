# IMS-VSLAM (issue 7): camera + IMU + wheel encoders in a sliding window with the slip factor.
# Public: preintegration.hpp, ims_system.hpp. Internal (Ceres inside): factors.hpp, estimator.hpp;
# initializer.hpp (the moving-start initialization; OpenCV's essential matrix inside).
robot_add_library(slam_vio ALIAS slam_vio
  SOURCES preintegration.cpp factors.cpp initializer.cpp estimator.cpp ims_system.cpp
  DEPS robot::api robot::slam_core robot::slam_geometry Eigen3::Eigen
  PRIVATE_DEPS robot::slam_klt robot::slam_odometry robot::slam_loop Ceres::ceres Threads::Threads opencv_core opencv_calib3d)
