// Transport security of every vrc endpoint: mutual TLS from certificate files, or plaintext by the
// explicit --plaintext, and the peer's identity from its certificate.
//
// Servers (rpc::ServerFlags::tls, see server.h) take --tls-cert, --tls-key and --tls-ca, all
// three: they present the certificate and require of every client a certificate signed by the CA
// (a client without one, or with one of another CA, fails the TLS handshake: its calls end
// UNAVAILABLE). A server started with neither the files nor --plaintext refuses to start
// (INVALID_ARGUMENT naming the flags). Clients (hmi, vrcbench, the planner towards collisiond and
// the machine box) take the same flags: --tls-ca to verify the server (its certificate must name
// the host the client dialled: the certificates of scripts/make-certs.sh carry localhost,
// 127.0.0.1 and the service names), --tls-cert/--tls-key as their own identity. A client given
// none of them speaks plaintext (it can reach only a server started with --plaintext).
//
// The files are watched (gRPC's FileWatcherCertificateProvider, every --tls-reload-s seconds): a
// certificate, key or CA bundle replaced on disk is used by the next handshake, without a restart
// (connections already open keep theirs; the servers close every connection after
// kMaxConnectionAgeMs). Replace key and certificate so that a reader never sees a mismatched pair
// (write beside, then rename; or swap a directory symlink, as Kubernetes does with Secrets).
//
// Identities: a peer's identity is its certificate's first URI SAN (SPIFFE style,
// "spiffe://vrc/planner"), else its first DNS SAN; "" in plaintext (there are no identities then).
//
// Thread-safety: the functions are thread-safe; TlsFlags is a plain value.
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "internal/cli/flags.h"

namespace vrc::rpc {

struct TlsFlags {
  std::string cert = "";   // PEM certificate (chain) this end presents
  std::string key = "";    // PEM private key of `cert`
  std::string ca = "";     // PEM CA bundle the peer's certificate must chain to
  bool plaintext = false;  // no transport security, no identities: only by this explicit flag
  int reload_s = 10;       // how often the files are checked for a change (seconds, 1..3600)

  // Registers --tls-cert, --tls-key, --tls-ca, --plaintext and --tls-reload-s.
  void Register(cli::FlagSet* flags);
  // True when any of the TLS files is given.
  bool tls() const { return !cert.empty() || !key.empty() || !ca.empty(); }
  // INVALID_ARGUMENT naming the flags: --plaintext together with TLS files; a server (`server`)
  // with neither, or without all three files; a client with --tls-cert but not --tls-key (or the
  // reverse) or with a certificate but no --tls-ca; --tls-reload-s outside 1..3600. NOT_FOUND
  // naming the flag and the path of a file that cannot be read.
  absl::Status Validate(bool server) const;
  // The arguments that start a child server (a bench's pods) on this transport: the three files
  // when tls(), else {"--plaintext"}.
  std::vector<std::string> ServerArgs() const;
};

// A server's credentials: mutual TLS from the files (validated as for a server), the client's
// certificate requested, required and verified against --tls-ca. INVALID_ARGUMENT/NOT_FOUND as
// Validate; FAILED_PRECONDITION with --plaintext (the caller uses grpc::InsecureServerCredentials).
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const TlsFlags& flags);

// A client's credentials: TLS verifying the server against --tls-ca (and its name against the
// dialled host), presenting --tls-cert when given; plaintext (insecure) without TLS files.
// INVALID_ARGUMENT/NOT_FOUND as Validate(false).
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(
    const TlsFlags& flags);

// Sets the credentials MakeChannel (channel.h) uses for every channel of this process that does
// not name its own (ChannelOptions::credentials): what a client's main calls once after parsing
// its flags. Errors as MakeChannelCredentials (the default is then left as it was: plaintext).
absl::Status ConfigureClientTransport(const TlsFlags& flags);
// The process's default client credentials: those of ConfigureClientTransport, else insecure.
std::shared_ptr<grpc::ChannelCredentials> DefaultChannelCredentials();

// The identity in an authentication context: its first URI SAN, else its first DNS SAN, else "".
std::string PeerIdentity(const grpc::AuthContext& auth);
// The caller's identity on a server call; "" in plaintext.
std::string CallerIdentity(const grpc::ServerContextBase& context);
// How the call came, for the services' info answers (ModelInfo.transport, PlannerInfo.transport):
// "mutual TLS, caller 'IDENTITY'", "TLS, caller without identity", or
// "plaintext (--plaintext): no identities".
std::string TransportOf(const grpc::ServerContextBase& context);
// Who a command comes from, for the machine box's control lease and its log: the caller's
// identity when it has one (then `claimed`, the request's free-text client_id, is ignored), else
// `claimed` (plaintext: the free text, as before identities existed).
std::string ClientOf(const grpc::ServerContextBase& context, const std::string& claimed);

}  // namespace vrc::rpc
