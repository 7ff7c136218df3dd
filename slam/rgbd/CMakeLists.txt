# OMFF-SLAM: RGB-D tracking, local mapping and relocalization with points, lines, planes and the
# Manhattan frame (paper section 3.1). Ceres and OpenCV stay inside (private).
robot_add_library(slam_rgbd ALIAS slam_rgbd
  SOURCES residuals.cpp pose_optimizer.cpp frame.cpp local_mapper.cpp triangulation.cpp wheel_prior.cpp omff_system.cpp
  DEPS robot::api robot::slam_core robot::slam_map robot::slam_features robot::slam_planes Eigen3::Eigen
  PRIVATE_DEPS robot::slam_geometry robot::slam_odometry robot::slam_loop Ceres::ceres opencv_core opencv_calib3d Threads::Threads)
