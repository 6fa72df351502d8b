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
#include "prometheus/histogram.h"
#include "prometheus/registry.h"

struct MHD_Daemon;

namespace vrc::metrics {

// Serves a registry as Prometheus text on http://HOST:PORT/metrics (any other path: 404).
//
// One event-driven thread (libmicrohttpd with epoll) serves every connection, so a client that
// connects and sends nothing, or sends its request slowly, holds no worker that a scrape needs:
// a scrape is answered while such clients wait. Each client's connections are bounded
// (kMaxConnectionsPerClient; more are closed at accept), all connections together too
// (kMaxConnections), and a connection idle for kIdleTimeoutS is closed.
//
// Thread-safety: the registry is collected on the exposer's thread; prometheus-cpp's registry is
// thread-safe. Destruction stops the thread and closes every connection.
class MetricsExposer {
 public:
  static constexpr unsigned kMaxConnections = 256;
  static constexpr unsigned kMaxConnectionsPerClient = 64;
  static constexpr unsigned kIdleTimeoutS = 10;

  // `listen` is "HOST:PORT" (HOST a name or an IP literal, "[v6]" for IPv6; port 0 picks a free
  // port) or "none" (then enabled() is false and nothing listens). Errors: INVALID_ARGUMENT for
  // a malformed address or a host that does not resolve, UNAVAILABLE when it cannot be bound
  // (naming it).
  static absl::StatusOr<std::unique_ptr<MetricsExposer>> Start(
      const std::string& listen, std::shared_ptr<prometheus::Registry> registry);
  ~MetricsExposer();

  bool enabled() const { return daemon_ != nullptr; }
  // The bound port (the real one when 0 was asked for); 0 when disabled.
  int port() const { return port_; }
  // "HOST:PORT" with the bound port; "none" when disabled.
  std::string address() const;

 private:
  MetricsExposer() = default;
  // The body of one scrape: the registry's families in the text format.
  std::string Scrape() const;
  friend struct ExposerAccess;

  std::string host_;
  int port_ = 0;
  std::shared_ptr<prometheus::Registry> registry_;
  MHD_Daemon* daemon_ = nullptr;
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
