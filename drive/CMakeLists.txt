# The CAN wheel driver. drive_protocol: CANopen/CiA 402 constants (header only); drive_can: the
# bus interface and its transports; drive: CANopen master, CiA 402, differential drive, safety;
# drive_sim: the simulated CiA 402 node.
add_library(drive_protocol INTERFACE)
add_library(robot::drive_protocol ALIAS drive_protocol)
target_include_directories(drive_protocol INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/protocol/include)

add_subdirectory(can)
add_subdirectory(master)
add_subdirectory(sim_node)
