vrc_library(testing SRCS test_robots.cc service_process.cc DEPS vrc::process vrc::model vrc::scene vrc::common absl::strings)
# Bin(): the programs of this build tree.
target_compile_definitions(vrc_testing PRIVATE VRC_BINARY_DIR="${CMAKE_BINARY_DIR}")
# PandaRobotsDir(): ../shared/robots beside the source tree.
target_compile_definitions(vrc_testing PRIVATE VRC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
