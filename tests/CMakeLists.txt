include(GoogleTest)
add_subdirectory(api)
add_subdirectory(slam)
add_subdirectory(sim)
