vrc_library(testing SRCS test_robots.cc service_process.cc DEPS absl::strings absl::status absl::statusor Threads::Threads)
