# Helpers shared by every module's CMakeLists.txt.

# robot_warnings(TARGET): the project's warning set, applied to project code only.
function(robot_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor)
  if(ROBOT_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# robot_add_library(NAME ALIAS SOURCES ... DEPS ... PRIVATE_DEPS ...)
# One library per module, with its public include folder `include/` beside its sources.
function(robot_add_library name)
  cmake_parse_arguments(ARG "" "ALIAS" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} ${ARG_SOURCES})
  add_library(robot::${ARG_ALIAS} ALIAS ${name})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  robot_warnings(${name})
endfunction()

# robot_add_executable(NAME SOURCES ... DEPS ...)
function(robot_add_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  robot_warnings(${name})
endfunction()

# robot_add_test(NAME SOURCES ... DEPS ...): a GoogleTest binary registered with CTest.
function(robot_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    ROBOT_FIXTURES_DIR="${PROJECT_SOURCE_DIR}/tests/fixtures"
    ROBOT_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  robot_warnings(${name})
  # Run through tests/tools/gtest_run: a suite whose SetUpTestSuite() throws must show as failed,
  # not as "Skipped" (see there).
  set_property(TARGET ${name} PROPERTY CROSSCOMPILING_EMULATOR ${PROJECT_SOURCE_DIR}/tests/tools/gtest_run)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()
