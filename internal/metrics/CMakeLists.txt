# vrc::metrics: the Prometheus registry exposer and shared bucket layouts of the servers.
vrc_library(metrics SRCS metrics.cc
  DEPS prometheus-cpp::core prometheus-cpp::pull absl::status absl::statusor absl::strings)
vrc_test(metrics_test SRCS metrics_test.cc DEPS vrc::metrics)
