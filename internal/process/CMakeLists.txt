# vrc::process: child processes (start, await the listening lines, signal, wait, kill on
# destruction), shell commands, free loopback ports, and the /proc CPU figures.
vrc_library(process SRCS child_process.cc cpu_usage.cc
  DEPS absl::status absl::statusor absl::strings Threads::Threads)
vrc_test(process_test SRCS child_process_test.cc cpu_usage_test.cc DEPS vrc::process vrc::common)
