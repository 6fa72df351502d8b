// A client of Prometheus's HTTP API, and a real Prometheus server run as a child process for the
// benches (Debian's `prometheus` binary): instant queries (/api/v1/query), and the wait until the
// server has scraped its targets after a given time.
#pragma once

#include <sys/types.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "internal/process/child_process.h"

namespace vrc::metrics {

// A real Prometheus server as a child process: `binary` with the configuration `config_yaml`
// (written to DIR/prometheus.yml), its TSDB in DIR/data, its log in DIR/prometheus.log, listening
// on a free loopback port. Killed (SIGTERM, then SIGKILL after 10 s) when destroyed, and by the
// kernel if this process dies first.
//
// Thread-safety: the queries are const and share no state; Start and destruction need one owner.
class PrometheusServer {
 public:
  // One series of an instant vector: its labels and value (NaN when Prometheus says so).
  struct Sample {
    std::map<std::string, std::string> labels;
    double value = 0;
  };

  // Starts it and waits up to timeout_s for /-/ready. Errors: INVALID_ARGUMENT when `dir` is not
  // writable (naming it); INTERNAL when `binary` cannot be run; UNAVAILABLE when it exits or
  // does not become ready (the end of its log quoted).
  static absl::StatusOr<std::unique_ptr<PrometheusServer>> Start(const std::string& binary,
                                                                 const std::string& dir,
                                                                 const std::string& config_yaml,
                                                                 double timeout_s = 30);
  ~PrometheusServer();

  const std::string& address() const { return address_; }  // "127.0.0.1:PORT"
  pid_t pid() const;

  // GET /api/v1/query?query=EXPR[&time=T]: the instant vector at `time` (now when
  // absl::InfinitePast()). Errors: UNAVAILABLE (cannot connect, an HTTP error: a bad expression
  // gives 400), INTERNAL when the answer is not a success with a vector result (naming the
  // expression and quoting the answer).
  absl::StatusOr<std::vector<Sample>> Query(const std::string& expr,
                                            absl::Time time = absl::InfinitePast()) const;
  // The single value of an expression that aggregates to one series (sum(...), count(...)).
  // NOT_FOUND naming the expression when the vector is empty; INTERNAL when it has several.
  absl::StatusOr<double> QueryValue(const std::string& expr,
                                    absl::Time time = absl::InfinitePast()) const;
  // Polls (every 0.1 s, up to timeout_s) until `selector` has exactly `expected` series, each
  // with a sample scraped after `after`: the targets' values as of `after` are then in the TSDB.
  // DEADLINE_EXCEEDED naming the selector and what was seen; a failed query's error.
  absl::Status WaitForScrapesAfter(const std::string& selector, int expected, absl::Time after,
                                   double timeout_s) const;

 private:
  PrometheusServer() = default;
  std::unique_ptr<process::ChildProcess> process_;
  std::string address_;
  std::string log_path_;
};

// The instant vector of an /api/v1/query answer `body` (JSON) for the expression `expr` (named in
// errors). INTERNAL quoting the answer when it is not a success with a vector result, when a
// series has no value or its value is not a number ("NaN", "+Inf", "-Inf" are numbers).
absl::StatusOr<std::vector<PrometheusServer::Sample>> ParseInstantVector(const std::string& body,
                                                                         const std::string& expr);

// A time as Prometheus's API takes it: Unix seconds with milliseconds ("1700000000.250").
std::string PrometheusTime(absl::Time t);

}  // namespace vrc::metrics
