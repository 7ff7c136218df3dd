# The estimation engine: one library per part, each with its public headers in include/slam/<part>.
add_subdirectory(core)
add_subdirectory(geometry)
add_subdirectory(features)
add_subdirectory(io)
add_subdirectory(odometry)
add_subdirectory(eval)
add_subdirectory(system)
add_subdirectory(tools)
