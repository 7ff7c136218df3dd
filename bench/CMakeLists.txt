# Benchmarks: programs that measure, never tests. Results and commands in bench/RESULTS.md.
robot_add_executable(sim_bench SOURCES sim_bench.cpp DEPS robot::sim)
robot_add_executable(drive_bench SOURCES drive_bench.cpp DEPS robot::drive robot::drive_testing)
robot_add_executable(ws_bench SOURCES ws_bench.cpp DEPS Boost::headers Threads::Threads)
