# The KLT front end of the IMS-VSLAM pipeline (issue 7). OpenCV is private: the public header
# speaks api::Image.
robot_add_library(slam_klt ALIAS slam_klt
  SOURCES tracker.cpp
  DEPS robot::api Eigen3::Eigen
  PRIVATE_DEPS robot::slam_geometry opencv_core opencv_imgproc opencv_video opencv_calib3d)
