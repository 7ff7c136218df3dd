robot_add_test(slam_eval_test
  SOURCES association_test.cpp statistics_test.cpp ate_test.cpp rpe_test.cpp report_test.cpp
          plot_test.cpp slam_eval_cli_test.cpp slip_test.cpp
  DEPS robot::slam_eval robot::slam_io nlohmann_json::nlohmann_json)
# The end-to-end tests run the built CLI.
add_dependencies(slam_eval_test slam_eval slip_eval slam_run)
target_compile_definitions(slam_eval_test PRIVATE SLAM_EVAL_BIN="$<TARGET_FILE:slam_eval>"
  SLIP_EVAL_BIN="$<TARGET_FILE:slip_eval>" SLAM_RUN_BIN="$<TARGET_FILE:slam_run>")
