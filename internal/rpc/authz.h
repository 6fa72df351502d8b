// Authorization of the calls a TLS server takes: which identity (tls.h: the client certificate's
// URI or DNS SAN) may call which method, from a policy file (--authz-policy) reloaded on change.
//
// Policy (YAML; JSON, being YAML, works too). Allow rules only; a call no rule allows is refused:
//   rules:
//     - name: planner-moves-the-arm            # optional, for the reader
//       identities: [spiffe://vrc/planner]     # exact identities, or "*": any authenticated one
//       methods: [vrc.v1.MachineBoxService/*]  # "pkg.Service/Method", "pkg.Service/*", or "*"
// Health (grpc.health.v1.Health) and reflection (grpc.reflection.*) are open to every
// authenticated client, whatever the policy. Without --authz-policy every client whose
// certificate comes from --tls-ca may call every method, except the server's guarded methods
// (ServerOptions::guarded_methods: the machine box's commands that move the arm or change its
// state), which no one may call until a policy names who may.
//
// Refusals: PERMISSION_DENIED "'IDENTITY' may not call /pkg.Service/Method (...)", and
// UNAUTHENTICATED naming the method for a certificate without a URI or DNS SAN; each is counted
// (AuthorizerOptions' counters: vrc_server_calls_refused_total{reason}).
//
// Reload: at most once a second a call looks at the file's modification time and size; a change
// loads it anew. A file that no longer parses (or is gone) keeps the policy in force and is said
// on stderr once per change.
//
// Thread-safety: AuthzPolicy is immutable; Authorizer is thread-safe (gRPC calls Process from its
// threads at once).
#pragma once

#include <grpcpp/security/auth_metadata_processor.h>
#include <grpcpp/server_context.h>

#include <atomic>
#include <functional>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "internal/common/mutex.h"
#include "prometheus/counter.h"

namespace vrc::rpc {

class AuthzPolicy {
 public:
  // Parses a policy. INVALID_ARGUMENT naming `origin` and the rule or key: not YAML, no `rules`
  // list, an unknown key, a rule without identities or methods, a method not of the forms above.
  static absl::StatusOr<AuthzPolicy> Parse(const std::string& text, const std::string& origin);
  // Parse of the file's content; NOT_FOUND naming the path when it cannot be read.
  static absl::StatusOr<AuthzPolicy> Load(const std::string& path);

  // Whether a rule allows `identity` to call `method` ("/pkg.Service/Method").
  bool Allows(absl::string_view identity, absl::string_view method) const;
  int rule_count() const { return static_cast<int>(rules_.size()); }

 private:
  struct Rule {
    std::string name;
    bool any_identity = false;
    std::set<std::string, std::less<>> identities;
    bool any_method = false;
    std::set<std::string, std::less<>> methods;   // "/pkg.Service/Method"
    std::set<std::string, std::less<>> services;  // "/pkg.Service/" (from "pkg.Service/*")
  };
  std::vector<Rule> rules_;
};

struct AuthorizerOptions {
  std::string name;         // the server's name, for its stderr lines ("machinebox")
  std::string policy_path;  // --authz-policy; "": no policy (see above)
  // Full method names ("/vrc.v1.MachineBoxService/Stop") nobody may call without a policy.
  std::vector<std::string> guarded_methods;
  prometheus::Counter* refused_unauthenticated = nullptr;  // not owned; may be null
  prometheus::Counter* refused_permission_denied = nullptr;
  // Called with each refusal (the audit trail, audit.h); may be null.
  std::function<void(const std::string& identity, absl::string_view method, const grpc::Status&)>
      on_refused = nullptr;
};

// gRPC's hook on a secure server's calls (grpc::ServerCredentials::SetAuthMetadataProcessor):
// decides each call before its handler runs, on the gRPC thread that received it.
class Authorizer final : public grpc::AuthMetadataProcessor {
 public:
  // Loads the policy (errors as AuthzPolicy::Load) when there is one.
  static absl::StatusOr<std::shared_ptr<Authorizer>> Create(AuthorizerOptions options);

  // OK, or the refusal (see above) of `identity` calling `method`; counts refusals.
  grpc::Status Decide(const std::string& identity, absl::string_view method);

  bool IsBlocking() const override { return false; }
  grpc::Status Process(const InputMetadata& auth_metadata, grpc::AuthContext* context,
                       OutputMetadata* consumed_auth_metadata,
                       OutputMetadata* response_metadata) override;

 private:
  explicit Authorizer(AuthorizerOptions options) : options_(std::move(options)) {}
  // Reloads the policy when its file changed (at most once a second).
  void MaybeReload();
  std::shared_ptr<const AuthzPolicy> policy() const ABSL_LOCKS_EXCLUDED(mu_);

  const AuthorizerOptions options_;
  std::set<std::string, std::less<>> guarded_;
  std::atomic<int64_t> next_check_ns_{0};
  mutable Mutex mu_;
  std::shared_ptr<const AuthzPolicy> policy_ ABSL_GUARDED_BY(mu_);
  int64_t file_mtime_ns_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t file_size_ ABSL_GUARDED_BY(mu_) = -1;
};

// An action a handler checks itself, beyond the method the call names (the planner asks it for
// a PlanRequest that executes: "/vrc.v1.PlannerService/Execute", which a policy grants like a
// method). OK in plaintext (no identity) and when no TLS server of this process has an
// authorizer; else the process authorizer's Decide (Server::Start makes its authorizer the
// process's: one TLS server per process, as every vrc main has). Thread-safe.
inline constexpr absl::string_view kExecuteAction = "/vrc.v1.PlannerService/Execute";
grpc::Status AuthorizeAction(const grpc::ServerContextBase& context, absl::string_view action);
// Makes `authorizer` (null: none) the process's, for AuthorizeAction.
void SetProcessAuthorizer(std::shared_ptr<Authorizer> authorizer);

}  // namespace vrc::rpc
