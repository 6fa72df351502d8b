vrc_library(scene SRCS scene.cc scenario.cc yaml_errors.cc yaml_fields.cc DEPS vrc::geometry vrc::common yaml-cpp absl::status absl::statusor absl::strings)
vrc_test(scene_test SRCS scene_test.cc scenario_test.cc DEPS vrc::scene)
# MoveIt's PlanningScene / MotionPlanRequest YAML. Its own target: it needs the robot model (to
# split joint values), which the plain scene format does not.
vrc_library(moveit_scene SRCS moveit_scene.cc DEPS vrc::scene vrc::model vrc::common yaml-cpp absl::status absl::statusor absl::strings)
vrc_test(moveit_scene_test SRCS moveit_scene_test.cc DEPS vrc::moveit_scene)
# Parse time per MotionBenchMaker problem (not a test: build/bin/moveit_scene_benchmark).
add_executable(moveit_scene_benchmark moveit_scene_benchmark.cc)
target_link_libraries(moveit_scene_benchmark PRIVATE vrc::moveit_scene benchmark::benchmark)
target_compile_definitions(moveit_scene_benchmark PRIVATE VRC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
