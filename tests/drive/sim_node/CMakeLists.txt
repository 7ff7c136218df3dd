robot_add_test(drive_sim_node_test
  SOURCES cia402_node_test.cpp drive_sim_process_test.cpp
  DEPS robot::drive_sim)
# The two-process test starts the drive_sim executable on the far end of a UDP tunnel.
add_dependencies(drive_sim_node_test drive_sim)
target_compile_definitions(drive_sim_node_test PRIVATE DRIVE_SIM_PATH="$<TARGET_FILE:drive_sim>")
