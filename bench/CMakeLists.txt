# Benchmarks: programs that measure, never tests. Results and commands in bench/RESULTS.md.
robot_add_executable(sim_bench SOURCES sim_bench.cpp DEPS robot::sim)
robot_add_executable(drive_bench SOURCES drive_bench.cpp DEPS robot::drive robot::drive_testing)
robot_add_executable(ws_bench SOURCES ws_bench.cpp DEPS Boost::headers Threads::Threads)
robot_add_executable(slip_bench SOURCES slip_bench.cpp DEPS robot::slam_odometry robot::slam_io)
robot_add_executable(dds_bench SOURCES dds_bench.cpp DEPS robot::server_dds robot::server_dds_types robot::server_core)
robot_add_executable(klt_bench SOURCES klt_bench.cpp DEPS robot::slam_klt robot::slam_io robot::slam_geometry opencv_core)
robot_add_executable(planes_bench SOURCES planes_bench.cpp
  DEPS robot::slam_planes robot::slam_features robot::slam_io opencv_core opencv_imgproc opencv_imgcodecs)
robot_add_executable(features_bench SOURCES features_bench.cpp DEPS robot::slam_features robot::slam_io)
# OpenCV contrib's RGB-D odometry, the OMFF pipeline's peer baseline (issue 4).
find_package(OpenCV 4.6 QUIET COMPONENTS core imgproc rgbd)
if(OpenCV_FOUND)
  robot_add_executable(rgbd_baseline SOURCES rgbd_baseline.cpp
    DEPS robot::slam_io robot::slam_core robot::slam_geometry nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_rgbd)
endif()
robot_add_executable(nav_bench SOURCES nav_bench.cpp DEPS robot::nav_sim nlohmann_json::nlohmann_json)
robot_add_executable(grid_transform_bench SOURCES grid_transform_bench.cpp DEPS robot::nav)
# The latency the ros2 source adds (issue 11): a forked publisher of RealSense-like topics on loopback.
robot_add_executable(live_bench SOURCES live_bench.cpp DEPS robot::server_live robot::server_live_publisher nlohmann_json::nlohmann_json)
target_compile_definitions(live_bench PRIVATE ROBOT_DDS_LOOPBACK_XML="${PROJECT_SOURCE_DIR}/server/dds/cyclonedds-loopback.xml")
robot_add_executable(loop_bench SOURCES loop_bench.cpp
  DEPS robot::slam_loop robot::slam_loop_testing robot::slam_io)
