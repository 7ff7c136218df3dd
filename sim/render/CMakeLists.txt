# sim_render: the simulator's scene (procedural textures, world layouts) and RGB-D renderer.
# OpenCV is private (only the top-down preview uses it); public headers need Eigen, api, geometry.
robot_add_library(sim_render ALIAS sim_render
  SOURCES texture.cpp texture_gen.cpp scene.cpp scene_builder.cpp worlds.cpp renderer.cpp
          preview.cpp
  DEPS robot::api robot::slam_geometry Eigen3::Eigen
  PRIVATE_DEPS opencv_core opencv_imgproc)
# The resolve loops of the rasterizer are written to be auto-vectorized; GCC's -O2 cost model
# ("very cheap") does not vectorize them, -O3 does (about 15 % faster per frame).
set_source_files_properties(renderer.cpp PROPERTIES COMPILE_OPTIONS "$<$<NOT:$<CONFIG:Debug>>:-O3>")

# Benchmark (not a test): renders 300 frames of the indoor world along its loop.
robot_add_executable(sim_render_bench
  SOURCES bench/render_bench.cpp
  DEPS robot::sim_render opencv_core opencv_imgproc opencv_imgcodecs)
