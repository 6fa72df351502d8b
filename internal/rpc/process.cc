#include "internal/rpc/process.h"

#include <grpc/grpc.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "google/protobuf/stubs/logging.h"
#include "internal/common/log_rate.h"

namespace vrc::rpc {
namespace {

// Protobuf's log lines (a request whose string field is not UTF-8 writes one of ~220 bytes as it
// is parsed) at most once a second; FATAL ones always (protobuf aborts after them).
void RateLimitedProtobufLog(google::protobuf::LogLevel level, const char* filename, int line,
                            const std::string& message) {
  static LogRateLimiter limiter;
  int64_t left_out = 0;
  if (level != google::protobuf::LOGLEVEL_FATAL &&
      !limiter.Allow(absl::GetCurrentTimeNanos(), &left_out)) {
    return;
  }
  static const char* const kLevel[] = {"INFO", "WARNING", "ERROR", "FATAL"};
  const int index = std::clamp(static_cast<int>(level), 0, 3);
  std::fprintf(stderr, "[libprotobuf %s %s:%d] %s", kLevel[index], filename, line, message.c_str());
  if (left_out > 0) {
    std::fprintf(stderr, " (%lld more protobuf log lines left out)",
                 static_cast<long long>(left_out));
  }
  std::fputc('\n', stderr);
}

}  // namespace

absl::Status ConfigureProcess(absl::string_view poll_strategy) {
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  google::protobuf::SetLogHandler(&RateLimitedProtobufLog);
  if (poll_strategy.empty()) return absl::OkStatus();
  if (poll_strategy != "poll" && poll_strategy != "epoll1") {
    return absl::InvalidArgumentError(
        absl::StrCat("--poll-strategy must be poll, epoll1 or empty, got '", poll_strategy, "'"));
  }
  if (grpc_is_initialized()) {
    return absl::FailedPreconditionError(
        absl::StrCat("--poll-strategy ", poll_strategy, ": gRPC is already initialized"));
  }
  // gRPC reads its configuration from the environment when it initializes.
  if (setenv("GRPC_POLL_STRATEGY", std::string(poll_strategy).c_str(), /*overwrite=*/1) != 0) {
    return absl::InternalError("setenv GRPC_POLL_STRATEGY failed");
  }
  return absl::OkStatus();
}

}  // namespace vrc::rpc
