robot_add_test(slam_rgbd_test
  SOURCES residuals_test.cpp pose_optimizer_test.cpp wheel_prior_test.cpp triangulation_test.cpp
  DEPS robot::slam_rgbd robot::slam_geometry Ceres::ceres)
# The residuals are internal to slam_rgbd; their Jacobian tests reach the internal header.
target_include_directories(slam_rgbd_test PRIVATE ${PROJECT_SOURCE_DIR}/slam/rgbd)

# The pipeline end to end, on sequences the sim library records in the test.
robot_add_test(omff_system_test
  SOURCES omff_system_test.cpp
  DEPS robot::slam_system robot::slam_rgbd robot::slam_io robot::slam_eval robot::sim)
# ATE bounds (m) over the 5 s sequences, from the measurement (docs/omff.md): regular room,
# camera only, 1.2 mm measured, bound 1 cm (the benchmark target is 1.5 cm over whole runs);
# sparse room with the wheels, 0.8 mm measured, bound 1 cm: the camera sees a bare floor, which
# fixes 3 of the 6 directions, the wheel odometry carries the other three.
target_compile_definitions(omff_system_test PRIVATE ATE_BOUND_REGULAR_M=0.01 ATE_BOUND_SPARSE_M=0.01)
