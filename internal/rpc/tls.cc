#include "internal/rpc/tls.h"

#include <grpcpp/security/tls_certificate_provider.h>
#include <grpcpp/security/tls_credentials_options.h>

#include <fstream>
#include <utility>

#include "absl/strings/str_cat.h"
#include "internal/common/mutex.h"

namespace vrc::rpc {
namespace {

absl::Status CheckReadable(absl::string_view flag, const std::string& path) {
  std::ifstream in(path);
  if (!in.good()) {
    return absl::NotFoundError(absl::StrCat(flag, ": cannot read '", path, "'"));
  }
  return absl::OkStatus();
}

std::shared_ptr<grpc::experimental::CertificateProviderInterface> MakeProvider(const TlsFlags& f) {
  return std::make_shared<grpc::experimental::FileWatcherCertificateProvider>(
      f.key, f.cert, f.ca, static_cast<unsigned int>(f.reload_s));
}

Mutex g_default_mu;
std::shared_ptr<grpc::ChannelCredentials>& DefaultCredentialsLocked()
    ABSL_EXCLUSIVE_LOCKS_REQUIRED(g_default_mu) {
  static auto* credentials = new std::shared_ptr<grpc::ChannelCredentials>();
  return *credentials;
}

}  // namespace

void TlsFlags::Register(cli::FlagSet* flags) {
  flags->Add("tls-cert", &cert,
             "PEM certificate this end presents (mutual TLS; watched for change)");
  flags->Add("tls-key", &key, "PEM private key of --tls-cert");
  flags->Add("tls-ca", &ca, "PEM CA bundle the peer's certificate must be signed by");
  flags->Add("plaintext", &plaintext,
             "no TLS, no identities (servers need either the --tls-* files or this flag)");
  flags->Add("tls-reload-s", &reload_s, "seconds between checks of the TLS files for a change");
}

absl::Status TlsFlags::Validate(bool server) const {
  if (plaintext && tls()) {
    return absl::InvalidArgumentError(
        "--plaintext contradicts --tls-cert/--tls-key/--tls-ca: give one or the other");
  }
  if (reload_s < 1 || reload_s > 3600) {
    return absl::InvalidArgumentError(
        absl::StrCat("--tls-reload-s must be in [1, 3600], got ", reload_s));
  }
  if (plaintext) return absl::OkStatus();
  if (server) {
    if (!tls()) {
      return absl::InvalidArgumentError(
          "no transport security chosen: give --tls-cert, --tls-key and --tls-ca (mutual TLS), "
          "or --plaintext (no TLS, no identities)");
    }
    if (cert.empty() || key.empty() || ca.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("a TLS server needs --tls-cert, --tls-key and --tls-ca; missing:",
                       cert.empty() ? " --tls-cert" : "", key.empty() ? " --tls-key" : "",
                       ca.empty() ? " --tls-ca" : ""));
    }
  } else if (tls()) {
    if (cert.empty() != key.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--tls-cert and --tls-key go together; missing ",
                       cert.empty() ? "--tls-cert" : "--tls-key"));
    }
    if (ca.empty()) {
      return absl::InvalidArgumentError("a TLS client needs --tls-ca to verify the server");
    }
  }
  for (const auto& [flag, path] : {std::pair<const char*, const std::string*>{"--tls-cert", &cert},
                                   {"--tls-key", &key},
                                   {"--tls-ca", &ca}}) {
    if (!path->empty()) {
      if (absl::Status s = CheckReadable(flag, *path); !s.ok()) return s;
    }
  }
  return absl::OkStatus();
}

std::vector<std::string> TlsFlags::ServerArgs() const {
  if (!tls()) return {"--plaintext"};
  return {"--tls-cert", cert, "--tls-key", key, "--tls-ca", ca};
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const TlsFlags& flags) {
  if (absl::Status s = flags.Validate(/*server=*/true); !s.ok()) return s;
  if (flags.plaintext) {
    return absl::FailedPreconditionError("--plaintext: a plaintext server has no TLS credentials");
  }
  grpc::experimental::TlsServerCredentialsOptions options(MakeProvider(flags));
  options.watch_root_certs();
  options.watch_identity_key_cert_pairs();
  options.set_cert_request_type(GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
  std::shared_ptr<grpc::ServerCredentials> credentials =
      grpc::experimental::TlsServerCredentials(options);
  if (credentials == nullptr) {
    return absl::InternalError(
        absl::StrCat("gRPC made no TLS server credentials of --tls-cert '", flags.cert, "'"));
  }
  return credentials;
}

absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(
    const TlsFlags& flags) {
  if (absl::Status s = flags.Validate(/*server=*/false); !s.ok()) return s;
  if (!flags.tls()) return grpc::InsecureChannelCredentials();
  grpc::experimental::TlsChannelCredentialsOptions options;
  options.set_certificate_provider(MakeProvider(flags));
  options.watch_root_certs();
  if (!flags.cert.empty()) options.watch_identity_key_cert_pairs();
  options.set_verify_server_certs(true);
  std::shared_ptr<grpc::ChannelCredentials> credentials =
      grpc::experimental::TlsCredentials(options);
  if (credentials == nullptr) {
    return absl::InternalError(
        absl::StrCat("gRPC made no TLS channel credentials of --tls-ca '", flags.ca, "'"));
  }
  return credentials;
}

absl::Status ConfigureClientTransport(const TlsFlags& flags) {
  absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
      MakeChannelCredentials(flags);
  if (!credentials.ok()) return credentials.status();
  MutexLock lock(&g_default_mu);
  DefaultCredentialsLocked() = *std::move(credentials);
  return absl::OkStatus();
}

std::shared_ptr<grpc::ChannelCredentials> DefaultChannelCredentials() {
  MutexLock lock(&g_default_mu);
  std::shared_ptr<grpc::ChannelCredentials>& credentials = DefaultCredentialsLocked();
  if (credentials == nullptr) credentials = grpc::InsecureChannelCredentials();
  return credentials;
}

std::string PeerIdentity(const grpc::AuthContext& auth) {
  for (const char* property : {GRPC_PEER_URI_PROPERTY_NAME, GRPC_PEER_DNS_PROPERTY_NAME}) {
    std::vector<grpc::string_ref> values = auth.FindPropertyValues(property);
    if (!values.empty()) return std::string(values.front().data(), values.front().size());
  }
  return "";
}

std::string CallerIdentity(const grpc::ServerContextBase& context) {
  std::shared_ptr<const grpc::AuthContext> auth = context.auth_context();
  return auth != nullptr ? PeerIdentity(*auth) : "";
}

std::string TransportOf(const grpc::ServerContextBase& context) {
  std::shared_ptr<const grpc::AuthContext> auth = context.auth_context();
  if (auth != nullptr) {
    const std::string identity = PeerIdentity(*auth);
    if (!identity.empty()) return absl::StrCat("mutual TLS, caller '", identity, "'");
    for (const grpc::string_ref& type :
         auth->FindPropertyValues(GRPC_TRANSPORT_SECURITY_TYPE_PROPERTY_NAME)) {
      if (type == "ssl") return "TLS, caller without identity";
    }
  }
  return "plaintext (--plaintext): no identities";
}

std::string ClientOf(const grpc::ServerContextBase& context, const std::string& claimed) {
  std::string identity = CallerIdentity(context);
  return identity.empty() ? claimed : identity;
}

}  // namespace vrc::rpc
