# vrc::metrics: the Prometheus registry exposer and shared bucket layouts of the servers.
vrc_library(metrics SRCS metrics.cc
  DEPS prometheus-cpp::core PkgConfig::microhttpd vrc::common absl::status absl::statusor absl::strings absl::time)
vrc_test(metrics_test SRCS metrics_test.cc DEPS vrc::metrics vrc::metrics_client)

# vrc::metrics_client: reading metrics back, for the benches: HTTP GET of a /metrics page, its
# text format, and Prometheus's query API on a Prometheus server run as a child process.
vrc_library(metrics_client SRCS http_get.cc prometheus_text.cc prometheus_server.cc
  DEPS vrc::process vrc::statistics nlohmann_json::nlohmann_json absl::status absl::statusor
       absl::strings absl::time)
vrc_test(metrics_client_test SRCS http_get_test.cc prometheus_text_test.cc prometheus_server_test.cc
  DEPS vrc::metrics_client vrc::metrics)
