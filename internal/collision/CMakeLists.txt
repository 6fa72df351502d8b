vrc_library(collision SRCS collision_checker.cc allowed_collision_matrix.cc fcl_checker.cc link_spheres.cc
  mesh_overlap.cc
  DEPS vrc::model vrc::scene vrc::common fcl absl::status absl::statusor absl::strings absl::span
    absl::flat_hash_map absl::inlined_vector)
vrc_test(collision_test SRCS collision_checker_test.cc fcl_checker_test.cc link_spheres_test.cc
  mesh_overlap_test.cc panda_collision_test.cc
  DEPS vrc::collision vrc::testing vrc::moveit_scene)
# One whole-robot query with and without the sphere prefilter (not a test:
# build/bin/fcl_checker_benchmark).
add_executable(fcl_checker_benchmark fcl_checker_benchmark.cc)
target_link_libraries(fcl_checker_benchmark PRIVATE vrc::collision vrc::moveit_scene vrc::testing
  benchmark::benchmark)
target_compile_definitions(fcl_checker_benchmark PRIVATE VRC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
