add_subdirectory(geometry)
add_subdirectory(features)
add_subdirectory(io)
add_subdirectory(eval)
