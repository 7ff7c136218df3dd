# server_dds: the DDS bridge (issue 8, docs/dds.md). Types come from api/dds/*.idl through Cyclone
# DDS's idlc (C backend: Debian 12 ships no Cyclone C++ binding), compiled into server_dds_types
# together with the C++ helpers that touch them (QoS, conversions, JSON). Only server_dds_types
# and the files linking it see Cyclone headers; server/dds/bridge.hpp does not.
enable_language(C)

set(ROBOT_DDS_IDL_DIR ${PROJECT_SOURCE_DIR}/api/dds)
idlc_generate(TARGET server_dds_idl
  FILES ${ROBOT_DDS_IDL_DIR}/builtin_interfaces.idl ${ROBOT_DDS_IDL_DIR}/std_msgs.idl
        ${ROBOT_DDS_IDL_DIR}/geometry_msgs.idl ${ROBOT_DDS_IDL_DIR}/nav_msgs.idl
        ${ROBOT_DDS_IDL_DIR}/robotd_msgs.idl ${ROBOT_DDS_IDL_DIR}/sensor_msgs.idl
  INCLUDES ${ROBOT_DDS_IDL_DIR}
  DEFAULT_EXTENSIBILITY final)

# The generated C (no project warnings: not our code) and the C++ layer over it.
add_library(server_dds_types STATIC types.cpp)
add_library(robot::server_dds_types ALIAS server_dds_types)
target_link_libraries(server_dds_types
  PRIVATE server_dds_idl
  PUBLIC CycloneDDS::ddsc robot::api nlohmann_json::nlohmann_json)
target_include_directories(server_dds_types PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/internal ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(server_dds_types SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
add_dependencies(server_dds_types server_dds_idl_generate)
set_source_files_properties(types.cpp PROPERTIES COMPILE_OPTIONS
  "-Wall;-Wextra;-Wpedantic;-Wshadow=local;-Wnon-virtual-dtor;$<$<BOOL:${ROBOT_WERROR}>:-Werror>")

robot_add_library(server_dds ALIAS server_dds
  SOURCES bridge.cpp
  DEPS robot::server_core robot::api Threads::Threads
  PRIVATE_DEPS robot::server_dds_types)

robot_add_executable(dds_echo SOURCES tools/dds_echo.cpp DEPS robot::server_dds_types)
