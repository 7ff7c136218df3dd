add_subdirectory(render)
robot_add_test(sim_test
  SOURCES world/diff_drive_test.cpp world/sensors_test.cpp world/path_test.cpp world/world_test.cpp
          world/scenario_test.cpp
  DEPS robot::sim robot::slam_odometry robot::slam_io)

robot_add_test(simgen_test SOURCES simgen_test.cpp DEPS)
target_compile_definitions(simgen_test PRIVATE SIMGEN_BIN="$<TARGET_FILE:simgen>")
add_dependencies(simgen_test simgen)
