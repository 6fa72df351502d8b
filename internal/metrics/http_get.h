// A minimal HTTP/1.0 client for the benches and tests: scraping a service's /metrics and asking
// Prometheus's HTTP API on loopback. Not a general HTTP client: IPv4 literal hosts, GET only, no
// redirects, no chunked bodies (HTTP/1.0 servers close after an unchunked body).
//
// Thread-safety: the functions share no state.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace vrc::metrics {

// GET http://HOST:PORT/PATH over HTTP/1.0 (address "HOST:PORT", an IPv4 host; path starting with
// "/", its query already encoded); the body. Socket reads and writes time out after timeout_s.
// INVALID_ARGUMENT naming the address when it is not IPv4HOST:PORT; UNAVAILABLE naming the
// address (and quoting the status line) when it cannot connect or the answer is not 200.
absl::StatusOr<std::string> HttpGet(const std::string& address, const std::string& path,
                                    double timeout_s = 5);

// `text` percent-encoded for a URL query parameter value (RFC 3986: every byte but the
// unreserved A-Z a-z 0-9 - . _ ~ becomes %XX, so a space is %20 and '+' is %2B).
std::string UrlEncode(absl::string_view text);

}  // namespace vrc::metrics
