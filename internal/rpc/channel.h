// Client channels with the project's limits: every vrc client (hmi, the planner's remote
// collision checkers and machine box client, the benches) creates its channels here, so that the
// message size limit and the keepalive settings are written once and match the servers'
// (server.h uses the same kMaxMessageBytes).
//
// Thread-safety: MakeChannel is thread-safe; a grpc::Channel is.
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

namespace vrc::rpc {

// Largest request or response message a server accepts or a client sends or receives (a batch
// of 65536 six-joint configurations is 3 MiB; a scene with meshes inline can be tens of MiB).
inline constexpr int kMaxMessageBytes = 64 << 20;
// Keepalive pings on an idle connection (ChannelOptions::keepalive): a dead peer is found within
// kKeepaliveTimeMs + kKeepaliveTimeoutMs instead of at the next TCP timeout.
inline constexpr int kKeepaliveTimeMs = 10'000;
inline constexpr int kKeepaliveTimeoutMs = 5'000;

struct ChannelOptions {
  // Balance calls over every address the target resolves to (gRPC's round_robin policy); false:
  // gRPC's default (pick_first).
  bool round_robin = false;
  // Send keepalive pings (kKeepaliveTimeMs, kKeepaliveTimeoutMs).
  bool keepalive = false;
  // The channel's transport security; null: the process's default (DefaultChannelCredentials in
  // tls.h: what the main set with ConfigureClientTransport from --tls-*/--plaintext, else
  // plaintext).
  std::shared_ptr<grpc::ChannelCredentials> credentials = nullptr;
};

// A channel to `target` (any gRPC target: "127.0.0.1:50051", "dns:///collisiond:50051",
// "ipv4:127.0.0.1:50061,127.0.0.1:50062") with kMaxMessageBytes both ways, with the transport
// security of options.credentials (see there). Connects lazily: errors surface as UNAVAILABLE on
// the first call.
std::shared_ptr<grpc::Channel> MakeChannel(const std::string& target,
                                           const ChannelOptions& options = {});

}  // namespace vrc::rpc
