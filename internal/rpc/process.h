// Process-wide settings of a vrc program that uses gRPC. Its main applies them once, at start-up,
// before the process's first gRPC object (channel, server, completion queue); no library call
// changes them.
//
//  - absl::Mutex deadlock detection off. Debian builds Abseil without NDEBUG, so detection is on,
//    and gRPC's locks are absl::Mutex: every lock would update a global lock graph, several times
//    per message. The project's own locks are vrc::Mutex (common/mutex.h), which it never touches.
//  - gRPC's polling engine (GRPC_POLL_STRATEGY): "poll", "epoll1", or "" for gRPC's default
//    (epoll1 on Linux) or what the environment already says. With epoll1 one poller serves the
//    whole process and hands each event to the thread it belongs to; with poll the thread waiting
//    on a call's completion queue reads, answers and writes it itself (ServerFlags::poll_strategy
//    says which servers default to it).
//  - Protobuf's log lines at most once a second (FATAL ones always): a client that sends a string
//    field that is not UTF-8 makes one per request.
//
// Thread-safety: call it from main before other threads start.
#pragma once

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace vrc::rpc {

// Errors: INVALID_ARGUMENT "--poll-strategy must be poll, epoll1 or empty, got 'X'";
// FAILED_PRECONDITION when a poll strategy is asked for once gRPC is initialized (it reads its
// configuration then). Deadlock detection is switched off either way.
absl::Status ConfigureProcess(absl::string_view poll_strategy = "");

}  // namespace vrc::rpc
