#include "internal/rpc/channel.h"

#include "absl/strings/string_view.h"
#include "absl/strings/strip.h"
#include "internal/rpc/tls.h"

namespace vrc::rpc {

std::shared_ptr<grpc::Channel> MakeChannel(const std::string& target,
                                           const ChannelOptions& options) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(kMaxMessageBytes);
  args.SetMaxSendMessageSize(kMaxMessageBytes);
  if (options.round_robin) args.SetLoadBalancingPolicyName("round_robin");
  if (options.keepalive) {
    args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, kKeepaliveTimeMs);
    args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, kKeepaliveTimeoutMs);
  }
  // A target of literal addresses ("ipv4:127.0.0.1:50061,127.0.0.1:50062") has no host name for
  // TLS to check: the server's certificate must name the first address (an IP SAN).
  for (absl::string_view scheme : {"ipv4:", "ipv6:"}) {
    absl::string_view rest = target;
    if (!absl::ConsumePrefix(&rest, scheme)) continue;
    rest = rest.substr(0, rest.find(','));
    if (absl::ConsumePrefix(&rest, "[")) {
      rest = rest.substr(0, rest.find(']'));
    } else {
      rest = rest.substr(0, rest.rfind(':'));
    }
    args.SetSslTargetNameOverride(std::string(rest));
  }
  return grpc::CreateCustomChannel(
      target, options.credentials != nullptr ? options.credentials : DefaultChannelCredentials(),
      args);
}

}  // namespace vrc::rpc
