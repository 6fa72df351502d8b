vrc_library(testing SRCS test_robots.cc service_process.cc DEPS absl::strings absl::status absl::statusor Threads::Threads)
# Bin(): the programs of this build tree.
target_compile_definitions(vrc_testing PRIVATE VRC_BINARY_DIR="${CMAKE_BINARY_DIR}")
