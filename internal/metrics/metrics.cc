#include "internal/metrics/metrics.h"

#include <cmath>
#include <exception>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace vrc::metrics {

absl::Status ParseHostPort(const std::string& address, const std::string& what, std::string* host,
                           int* port) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": '", address, "' is not HOST:PORT (e.g. 127.0.0.1:0)"));
  }
  std::string h = address.substr(0, colon);
  if (h.front() == '[' && h.back() != ']') {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": '", address, "' has an unclosed IPv6 bracket"));
  }
  int p = -1;
  if (!absl::SimpleAtoi(address.substr(colon + 1), &p) || p < 0 || p > 65535) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": port '", address.substr(colon + 1),
                                                   "' of '", address, "' is not in 0..65535"));
  }
  *host = std::move(h);
  *port = p;
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<MetricsExposer>> MetricsExposer::Start(
    const std::string& listen, std::shared_ptr<prometheus::Registry> registry) {
  std::unique_ptr<MetricsExposer> out(new MetricsExposer());
  out->registry_ = std::move(registry);
  if (listen == "none") return out;
  int port = 0;
  if (absl::Status s = ParseHostPort(listen, "--metrics-listen", &out->host_, &port); !s.ok()) {
    return s;
  }
  // civetweb reports a bind failure by throwing; this is the edge where it becomes a status.
  try {
    out->exposer_ = std::make_unique<prometheus::Exposer>(listen, /*num_threads=*/2);
  } catch (const std::exception& e) {
    return absl::UnavailableError(
        absl::StrCat("--metrics-listen: cannot listen on ", listen, ": ", e.what()));
  }
  const std::vector<int> ports = out->exposer_->GetListeningPorts();
  if (ports.empty()) {
    return absl::UnavailableError(absl::StrCat("--metrics-listen: cannot listen on ", listen));
  }
  out->port_ = ports.front();
  if (out->registry_ != nullptr) out->exposer_->RegisterCollectable(out->registry_);
  return out;
}

MetricsExposer::~MetricsExposer() = default;

std::string MetricsExposer::address() const {
  if (!enabled()) return "none";
  return absl::StrCat(host_, ":", port_);
}

prometheus::Histogram::BucketBoundaries LatencyBucketsSeconds() {
  prometheus::Histogram::BucketBoundaries b;
  for (int exponent = -6; exponent <= 0; ++exponent) {
    for (double m : {1.0, 2.0, 5.0}) b.push_back(m * std::pow(10.0, exponent));
  }
  b.push_back(10.0);
  return b;
}

prometheus::Histogram::BucketBoundaries BatchSizeBuckets() {
  prometheus::Histogram::BucketBoundaries b;
  for (double v = 1; v <= 65536; v *= 2) b.push_back(v);
  return b;
}

}  // namespace vrc::metrics
