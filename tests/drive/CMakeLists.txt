add_subdirectory(can)
add_subdirectory(master)
add_subdirectory(sim_node)
add_subdirectory(integration)
