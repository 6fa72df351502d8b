vrc_library(testing SRCS test_robots.cc service_process.cc fault_proxy.cc DEPS vrc::process vrc::model vrc::scene vrc::common absl::strings)
# Bin(): the programs of this build tree.
target_compile_definitions(vrc_testing PRIVATE VRC_BINARY_DIR="${CMAKE_BINARY_DIR}")
# PandaRobotsDir(): ../shared/robots beside the source tree.
target_compile_definitions(vrc_testing PRIVATE VRC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
vrc_test(fault_proxy_test SRCS fault_proxy_test.cc DEPS vrc::testing vrc::process)
