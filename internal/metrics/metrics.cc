#include "internal/metrics/metrics.h"

#include <microhttpd.h>
#include <netdb.h>
#include <sys/socket.h>

#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <string_view>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "internal/common/log_rate.h"
#include "prometheus/text_serializer.h"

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

// The daemon's request callback: /metrics gets the registry's text, anything else 404.
struct ExposerAccess {
  static MHD_Result Answer(void* cls, MHD_Connection* connection, const char* url,
                           const char* method, const char* /*version*/, const char* /*upload_data*/,
                           size_t* /*upload_data_size*/, void** /*req_cls*/) {
    const auto* exposer = static_cast<const MetricsExposer*>(cls);
    unsigned int code = MHD_HTTP_OK;
    std::string body;
    const char* content_type = "text/plain; version=0.0.4; charset=utf-8";
    if (std::string_view(method) != MHD_HTTP_METHOD_GET &&
        std::string_view(method) != MHD_HTTP_METHOD_HEAD) {
      code = MHD_HTTP_METHOD_NOT_ALLOWED;
      body = "only GET /metrics\n";
      content_type = "text/plain";
    } else if (std::string_view(url) != "/metrics") {
      code = MHD_HTTP_NOT_FOUND;
      body = "not found: the metrics are at /metrics\n";
      content_type = "text/plain";
    } else {
      body = exposer->Scrape();
    }
    MHD_Response* response =
        MHD_create_response_from_buffer(body.size(), body.data(), MHD_RESPMEM_MUST_COPY);
    if (response == nullptr) return MHD_NO;  // out of memory: libmicrohttpd closes the connection
    MHD_add_response_header(response, MHD_HTTP_HEADER_CONTENT_TYPE, content_type);
    const MHD_Result queued = MHD_queue_response(connection, code, response);
    MHD_destroy_response(response);
    return queued;
  }
};

namespace {

// libmicrohttpd's own messages (a client that closed with half a request, the connection bound
// reached, a failed accept) go to stderr at most once a second: each is caused by a client, and
// a client must not be able to fill the log. The count of those left out is printed with the
// next one.
void LogDaemonError(void* /*cls*/, const char* format, va_list args) {
  static LogRateLimiter limiter;
  int64_t left_out = 0;
  if (!limiter.Allow(absl::GetCurrentTimeNanos(), &left_out)) return;
  char line[512];
  vsnprintf(line, sizeof(line), format, args);
  if (left_out > 0) {
    std::fprintf(stderr, "metrics: %s (%lld more like it left out)\n",
                 std::string(absl::StripTrailingAsciiWhitespace(line)).c_str(),
                 static_cast<long long>(left_out));
  } else {
    std::fprintf(stderr, "metrics: %s", line);
  }
}

}  // namespace

absl::StatusOr<std::unique_ptr<MetricsExposer>> MetricsExposer::Start(
    const std::string& listen, std::shared_ptr<prometheus::Registry> registry) {
  std::unique_ptr<MetricsExposer> out(new MetricsExposer());
  out->registry_ = std::move(registry);
  if (listen == "none") return out;
  int port = 0;
  if (absl::Status s = ParseHostPort(listen, "--metrics-listen", &out->host_, &port); !s.ok()) {
    return s;
  }
  std::string name = out->host_;
  if (name.size() >= 2 && name.front() == '[') name = name.substr(1, name.size() - 2);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  if (int rc = getaddrinfo(name.c_str(), std::to_string(port).c_str(), &hints, &found); rc != 0) {
    return absl::InvalidArgumentError(absl::StrCat("--metrics-listen: host '", out->host_, "' of '",
                                                   listen, "': ", gai_strerror(rc)));
  }
  std::unique_ptr<addrinfo, void (*)(addrinfo*)> first(found, freeaddrinfo);
  unsigned int flags = MHD_USE_EPOLL_INTERNAL_THREAD | MHD_USE_ERROR_LOG;
  if (first->ai_family == AF_INET6) flags |= MHD_USE_IPv6;
  out->daemon_ = MHD_start_daemon(
      flags, static_cast<uint16_t>(port), /*apc=*/nullptr, /*apc_cls=*/nullptr,
      &ExposerAccess::Answer, out.get(), MHD_OPTION_EXTERNAL_LOGGER, &LogDaemonError, nullptr,
      MHD_OPTION_SOCK_ADDR, first->ai_addr, MHD_OPTION_CONNECTION_LIMIT, kMaxConnections,
      MHD_OPTION_PER_IP_CONNECTION_LIMIT, kMaxConnectionsPerClient, MHD_OPTION_CONNECTION_TIMEOUT,
      kIdleTimeoutS, MHD_OPTION_END);
  if (out->daemon_ == nullptr) {
    return absl::UnavailableError(
        absl::StrCat("--metrics-listen: cannot listen on ", listen, ": ", std::strerror(errno)));
  }
  const MHD_DaemonInfo* info = MHD_get_daemon_info(out->daemon_, MHD_DAEMON_INFO_BIND_PORT);
  out->port_ = info != nullptr ? info->port : port;
  return out;
}

MetricsExposer::~MetricsExposer() {
  if (daemon_ != nullptr) MHD_stop_daemon(daemon_);
}

std::string MetricsExposer::Scrape() const {
  if (registry_ == nullptr) return "";
  return prometheus::TextSerializer().Serialize(registry_->Collect());
}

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
