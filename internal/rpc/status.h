// The one place where absl::Status and grpc::Status meet. Both use the google.rpc codes, so the
// mapping keeps the code and the message; a gRPC status from the transport (UNAVAILABLE,
// DEADLINE_EXCEEDED) becomes the absl status of the same code, its message prefixed with what
// was being called.
#pragma once

#include <grpcpp/support/status.h>

#include <cstddef>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace vrc::rpc {

// A status message sent to a client is cut to this many bytes (then "... (N bytes)"): gRPC sends
// it as metadata, which a client refuses beyond 8 KiB, so a message that echoes much of a
// request would otherwise reach the client as a transport error.
inline constexpr size_t kMaxStatusMessageBytes = 2048;

grpc::Status ToGrpcStatus(const absl::Status& status);
// `what` names the call for the message ("collisiond 127.0.0.1:50061 CheckBatch"); may be empty.
absl::Status FromGrpcStatus(const grpc::Status& status, absl::string_view what = "");

}  // namespace vrc::rpc
