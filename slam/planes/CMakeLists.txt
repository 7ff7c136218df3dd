# Planes from depth (AHC on the organized cloud, Feng et al. 2014), plane matching helpers and
# the Manhattan frame. Eigen only: no OpenCV, no Ceres.
robot_add_library(slam_planes ALIAS slam_planes
  SOURCES plane.cpp plane_extractor.cpp manhattan.cpp
  DEPS robot::api robot::slam_geometry Eigen3::Eigen)
