vrc_library(testing SRCS test_robots.cc DEPS absl::strings)
