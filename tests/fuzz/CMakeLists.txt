# Fuzz targets (issue 14): one LLVMFuzzerTestOneInput per parser of outside input, each with its
# seed corpus in corpus/<target>/ (hand-made inputs and the regression inputs of crashes found).
#
# Normal build: each target links replay_main.cc and the test fuzz_<target>_replay runs it over
# its corpus, so the corpora run in CI as ordinary tests.
# -DVRC_FUZZ=ON (clang; scripts/fuzz.sh): the whole build is instrumented (fuzzer-no-link, ASan,
# UBSan) and each target links libFuzzer. The tests are then fuzz_<target>_replay (the corpus with
# -runs=0) and fuzz_<target>_run (label `fuzz`, ctest -L '^fuzz$'): 10 s of fuzzing from the
# corpus, new inputs going to the build tree (fuzz-work/<target>), never to the source tree.

# The header with FuzzedDataProvider comes with clang; the gcc build takes it from there too.
file(GLOB _vrc_fdp_candidates /usr/lib/llvm-*/lib/clang/*/include/fuzzer/FuzzedDataProvider.h)
if(NOT _vrc_fdp_candidates)
  message(FATAL_ERROR "fuzzer/FuzzedDataProvider.h not found (install clang, scripts/install-deps.sh)")
endif()
list(GET _vrc_fdp_candidates 0 _vrc_fdp)
# Only that header: the rest of clang's resource directory must not shadow gcc's own headers.
set(_vrc_fdp_include "${CMAKE_CURRENT_BINARY_DIR}/include")
file(MAKE_DIRECTORY "${_vrc_fdp_include}/fuzzer")
configure_file("${_vrc_fdp}" "${_vrc_fdp_include}/fuzzer/FuzzedDataProvider.h" COPYONLY)

add_library(vrc_fuzz_util STATIC fuzz_util.cc)
target_include_directories(vrc_fuzz_util PUBLIC ${PROJECT_SOURCE_DIR} ${_vrc_fdp_include})
target_link_libraries(vrc_fuzz_util PUBLIC vrc::model)

# vrc_fuzz_target(NAME SRCS ... DEPS ...): the executable fuzz_NAME and its tests.
function(vrc_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  set(target fuzz_${name})
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(NOT IS_DIRECTORY ${corpus})
    message(FATAL_ERROR "fuzz target ${name} has no seed corpus ${corpus}")
  endif()
  add_executable(${target} ${ARG_SRCS})
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  target_link_libraries(${target} PRIVATE vrc_fuzz_util ${ARG_DEPS})
  add_dependencies(${target} vrc_robot_data vrc_data)
  if(VRC_FUZZ)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
    set(work ${CMAKE_BINARY_DIR}/fuzz-work/${name})
    file(MAKE_DIRECTORY ${work})
    add_test(NAME ${target}_replay COMMAND ${target} -runs=0 ${corpus})
    add_test(NAME ${target}_run
      COMMAND ${target} -max_total_time=10 -timeout=10 -rss_limit_mb=2048
              -artifact_prefix=${work}/ ${work} ${corpus})
    set_tests_properties(${target}_run PROPERTIES TIMEOUT 60 LABELS fuzz)
  else()
    target_sources(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cc)
    add_test(NAME ${target}_replay COMMAND ${target} ${corpus})
  endif()
  set_tests_properties(${target}_replay PROPERTIES TIMEOUT 120 LABELS fuzz_replay)
endfunction()

vrc_fuzz_target(urdf SRCS fuzz_urdf.cc DEPS vrc::model)
vrc_fuzz_target(srdf SRCS fuzz_srdf.cc DEPS vrc::model)
vrc_fuzz_target(scene SRCS fuzz_scene.cc DEPS vrc::scene)
vrc_fuzz_target(scenario SRCS fuzz_scenario.cc DEPS vrc::scene)
vrc_fuzz_target(moveit SRCS fuzz_moveit.cc DEPS vrc::moveit_scene vrc::testing)
vrc_fuzz_target(machine_config SRCS fuzz_machine_config.cc DEPS vrc::machine vrc::testing)
vrc_fuzz_target(candump SRCS fuzz_candump.cc DEPS vrc::canbus absl::strings)
vrc_fuzz_target(powercube SRCS fuzz_powercube.cc DEPS vrc::drives)
vrc_fuzz_target(authz SRCS fuzz_authz.cc DEPS vrc::rpc)
vrc_fuzz_target(plan_json SRCS fuzz_plan_json.cc DEPS vrc::cli)
vrc_fuzz_target(collision_request SRCS fuzz_collision_request.cc
  DEPS vrc::collision_service vrc::rpc vrc::testing)
vrc_fuzz_target(plan_request SRCS fuzz_plan_request.cc DEPS vrc::plan_convert vrc::rpc)
vrc_fuzz_target(machinebox_request SRCS fuzz_machinebox_request.cc
  DEPS vrc::machine vrc::rpc vrc::testing)
