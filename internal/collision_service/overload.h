// What collisiond and its clients agree on when a pod sheds load: a check that finds
// CollisionServiceOptions::max_waiting_checks calls already waiting for a compute slot is refused
// at once with RESOURCE_EXHAUSTED and a message that starts with kOverloadedPrefix. Another pod,
// or the same one a moment later, may take it: RemoteCollisionChecker repeats such a call after
// a backoff (as after UNAVAILABLE), and only such a one: a scene or model over a size bound is
// RESOURCE_EXHAUSTED too, and repeating it cannot help.
#pragma once

#include "absl/status/status.h"
#include "absl/strings/match.h"

namespace vrc::rpc {

inline constexpr char kOverloadedPrefix[] = "collisiond overloaded: ";

// True for the pod's load-shedding refusal (not for a bound on a scene's or model's size).
inline bool IsOverloaded(const absl::Status& status) {
  return status.code() == absl::StatusCode::kResourceExhausted &&
         absl::StartsWith(status.message(), kOverloadedPrefix);
}

}  // namespace vrc::rpc
