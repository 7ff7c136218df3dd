robot_add_test(nav_test
  SOURCES grid_test.cpp planner_test.cpp local_planner_test.cpp navigator_test.cpp tracker_test.cpp
  DEPS robot::nav)
robot_add_test(nav_sim_test SOURCES closed_loop_test.cpp DEPS robot::nav_sim)
