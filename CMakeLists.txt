cmake_minimum_required(VERSION 3.25)
project(robotd VERSION 0.1.0 DESCRIPTION "Visual SLAM robot daemon" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

option(ROBOT_WERROR "Treat warnings in project code as errors" OFF)
option(ROBOT_BUILD_TESTS "Build the tests" ON)

include(cmake/robot.cmake)

# Every dependency comes from a Debian 12 package (see scripts/setup).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs features2d ximgproc line_descriptor)
find_package(Ceres 2.1 REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(CycloneDDS REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(api)
add_subdirectory(slam)
add_subdirectory(sim)
add_subdirectory(drive)
add_subdirectory(nav)
add_subdirectory(server)
add_subdirectory(bench)

if(ROBOT_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
