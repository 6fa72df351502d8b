#include "internal/rpc/process.h"

#include <grpc/grpc.h>

#include <cstdlib>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"

namespace vrc::rpc {

absl::Status ConfigureProcess(absl::string_view poll_strategy) {
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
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
