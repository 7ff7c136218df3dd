# Navigation: occupancy grid, global planner (A*), local planner (DWA), obstacle tracking, the
# goal lifecycle (nav::Navigator). nav_sim: the closed-loop simulation harness (bench, tests).
robot_add_library(nav ALIAS nav
  SOURCES src/occupancy_grid.cpp src/distance_field.cpp src/global_planner.cpp src/local_planner.cpp
          src/obstacle_tracker.cpp src/navigator.cpp
  DEPS robot::api Eigen3::Eigen)

add_subdirectory(sim)
