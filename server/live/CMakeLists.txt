# server_live: live sensor input (issue 11, docs/config.md "Live sources", docs/hardware.md):
# ROS 2 topics over Cyclone DDS and a V4L2 camera behind server::live::Source. The public headers
# (source.hpp and the Cyclone-free helpers: encodings, pairing, clock, health) include neither
# Cyclone nor OpenCV; ros2_source.cpp links server_dds_types, v4l2_source.cpp OpenCV's videoio,
# both privately.
find_package(OpenCV 4.6 REQUIRED COMPONENTS core videoio)
robot_add_library(server_live ALIAS server_live
  SOURCES allocator.cpp health.cpp clock_mapper.cpp stamp_gaps.cpp frame_pairer.cpp image_encoding.cpp input_core.cpp ros2_source.cpp v4l2_source.cpp
  DEPS robot::api Threads::Threads
  PRIVATE_DEPS robot::server_dds_types opencv_core opencv_videoio)

target_include_directories(server_live PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/internal)

# The publisher of the RealSense driver's topics (dds_play, the tests, the benchmark); Cyclone inside.
add_library(server_live_publisher STATIC sensor_publisher.cpp)
add_library(robot::server_live_publisher ALIAS server_live_publisher)
target_link_libraries(server_live_publisher PUBLIC robot::server_dds_types robot::server_live robot::api)
target_include_directories(server_live_publisher PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/internal)
robot_warnings(server_live_publisher)

# dds_play DATASET_DIR: a recorded dataset published as the RealSense ROS 2 driver's topics.
robot_add_executable(dds_play SOURCES tools/dds_play.cpp
  DEPS robot::server_live_publisher robot::slam_io)
