# vrc_library(NAME SRCS ... [DEPS ...]): one library per concern, aliased vrc::NAME.
function(vrc_library name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_library(vrc_${name} ${ARG_SRCS})
  add_library(vrc::${name} ALIAS vrc_${name})
  target_include_directories(vrc_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(vrc_${name} PUBLIC ${ARG_DEPS})
endfunction()

# vrc_test(NAME SRCS ... [DEPS ...]): a GoogleTest binary registered with CTest.
function(vrc_test name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SRCS})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    VRC_SOURCE_DIR="${PROJECT_SOURCE_DIR}" VRC_BINARY_DIR="${CMAKE_BINARY_DIR}")
  include(GoogleTest)
  gtest_discover_tests(${name} WORKING_DIRECTORY ${CMAKE_BINARY_DIR} DISCOVERY_TIMEOUT 60)
endfunction()
