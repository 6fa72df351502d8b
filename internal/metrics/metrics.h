// Prometheus metrics for the vrc servers: one registry per process, served over HTTP on its own
// port (--metrics-listen), and the bucket layouts the services share.
//
// Metric names follow vrc_<service>_<what>_<unit> (vrc_collisiond_query_latency_seconds,
// vrc_collisiond_configurations_total). prometheus-cpp's types are used directly: a service
// builds its families on the registry it is given (prometheus::BuildCounter() ... .Register()).
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "prometheus/exposer.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"

namespace vrc::metrics {

// Serves a registry as text on http://HOST:PORT/metrics.
//
// Destroying an exposer that has served a scrape takes about 2 s (civetweb joins its workers
// after their poll timeout), so a process keeps one for its lifetime and tests share one.
class MetricsExposer {
 public:
  // `listen` is "HOST:PORT" (port 0 picks a free port; "[::]:PORT" for IPv6) or "none" (then
  // enabled() is false and nothing listens). Errors: INVALID_ARGUMENT for a malformed address,
  // UNAVAILABLE when it cannot be bound (naming it).
  static absl::StatusOr<std::unique_ptr<MetricsExposer>> Start(
      const std::string& listen, std::shared_ptr<prometheus::Registry> registry);
  ~MetricsExposer();

  bool enabled() const { return exposer_ != nullptr; }
  // The bound port (the real one when 0 was asked for); 0 when disabled.
  int port() const { return port_; }
  // "HOST:PORT" with the bound port; "none" when disabled.
  std::string address() const;

 private:
  MetricsExposer() = default;

  std::string host_;
  int port_ = 0;
  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<prometheus::Exposer> exposer_;
};

// Latency buckets (s) for calls from 1 us to 1 s and beyond: 1, 2, 5 per decade from 1e-6 to 10.
prometheus::Histogram::BucketBoundaries LatencyBucketsSeconds();
// Batch-size buckets (configurations per call): powers of two from 1 to 65536.
prometheus::Histogram::BucketBoundaries BatchSizeBuckets();

// Splits "HOST:PORT" (HOST may be "[v6]") into host and port. INVALID_ARGUMENT naming `what`
// ("--listen") for a missing colon, an empty host or a port outside 0..65535.
absl::Status ParseHostPort(const std::string& address, const std::string& what, std::string* host,
                           int* port);

}  // namespace vrc::metrics
