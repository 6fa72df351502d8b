vrc_library(scene SRCS scene.cc scenario.cc yaml_errors.cc DEPS vrc::geometry vrc::common yaml-cpp absl::status absl::statusor absl::strings)
vrc_test(scene_test SRCS scene_test.cc scenario_test.cc DEPS vrc::scene)
