# Point and line features: ORB (pyramid, gridded FAST, steered BRIEF), descriptor matching and a
# keypoint grid, FLD segments with LBD descriptors, line back-projection with depth.
# OpenCV (imgproc, features2d, ximgproc, line_descriptor) is private: the public headers speak
# GrayImage, api::Image and Eigen.
robot_add_library(slam_features ALIAS slam_features
  SOURCES
    gray_image.cpp
    orb.cpp
    matching.cpp
    lines.cpp
    backproject.cpp
  DEPS robot::api robot::slam_geometry Eigen3::Eigen
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_features2d opencv_ximgproc
    opencv_line_descriptor)
