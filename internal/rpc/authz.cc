#include "internal/rpc/authz.h"

#include <sys/stat.h>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "internal/rpc/tls.h"

namespace vrc::rpc {
namespace {

// Open to every authenticated client whatever the policy.
constexpr absl::string_view kOpenServices[] = {
    "/grpc.health.v1.Health/",
    "/grpc.reflection.v1alpha.ServerReflection/",
    "/grpc.reflection.v1.ServerReflection/",
};

int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// What tells a changed policy file apart: its modification time (ns) and size; {-1, -2} when the
// file cannot be stat'ed, which no readable file matches.
std::pair<int64_t, int64_t> FileStamp(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) return {-1, -2};
  return {st.st_mtim.tv_sec * 1'000'000'000LL + st.st_mtim.tv_nsec, st.st_size};
}

absl::StatusOr<std::vector<std::string>> StringList(const YAML::Node& node,
                                                    const std::string& where, const char* key) {
  const YAML::Node list = node[key];
  if (!list || !list.IsSequence() || list.size() == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": '", key, "' must be a non-empty list of strings"));
  }
  std::vector<std::string> out;
  for (const YAML::Node& item : list) {
    if (!item.IsScalar() || item.Scalar().empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": '", key, "' holds an entry that is not a non-empty string"));
    }
    out.push_back(item.Scalar());
  }
  return out;
}

}  // namespace

absl::StatusOr<AuthzPolicy> AuthzPolicy::Parse(const std::string& text, const std::string& origin) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(origin, ": not YAML: ", e.what()));
  }
  if (!root.IsMap() || !root["rules"] || !root["rules"].IsSequence()) {
    return absl::InvalidArgumentError(absl::StrCat(origin, ": needs a 'rules' list"));
  }
  for (const auto& entry : root) {
    if (entry.first.Scalar() != "rules") {
      return absl::InvalidArgumentError(
          absl::StrCat(origin, ": unknown key '", entry.first.Scalar(), "' (only 'rules')"));
    }
  }
  AuthzPolicy policy;
  int index = 0;
  for (const YAML::Node& node : root["rules"]) {
    std::string where = absl::StrCat(origin, ": rules[", index++, "]");
    if (!node.IsMap()) return absl::InvalidArgumentError(absl::StrCat(where, ": not a map"));
    Rule rule;
    for (const auto& entry : node) {
      const std::string& key = entry.first.Scalar();
      if (key != "name" && key != "identities" && key != "methods") {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": unknown key '", key, "' (name, identities, methods)"));
      }
    }
    if (node["name"]) {
      rule.name = node["name"].Scalar();
      where = absl::StrCat(where, " (", rule.name, ")");
    }
    absl::StatusOr<std::vector<std::string>> identities = StringList(node, where, "identities");
    if (!identities.ok()) return identities.status();
    for (std::string& identity : *identities) {
      if (identity == "*") {
        rule.any_identity = true;
      } else {
        rule.identities.insert(std::move(identity));
      }
    }
    absl::StatusOr<std::vector<std::string>> methods = StringList(node, where, "methods");
    if (!methods.ok()) return methods.status();
    for (const std::string& method : *methods) {
      if (method == "*") {
        rule.any_method = true;
        continue;
      }
      const std::string full = absl::StartsWith(method, "/") ? method : absl::StrCat("/", method);
      const size_t slash = full.find('/', 1);
      if (slash == std::string::npos || slash == 1 || slash + 1 == full.size() ||
          full.find('/', slash + 1) != std::string::npos ||
          (full.find('*') != std::string::npos && full.substr(slash + 1) != "*")) {
        return absl::InvalidArgumentError(absl::StrCat(
            where, ": method '", method, "' is not pkg.Service/Method, pkg.Service/* or *"));
      }
      if (full.substr(slash + 1) == "*") {
        rule.services.insert(full.substr(0, slash + 1));
      } else {
        rule.methods.insert(full);
      }
    }
    policy.rules_.push_back(std::move(rule));
  }
  return policy;
}

absl::StatusOr<AuthzPolicy> AuthzPolicy::Load(const std::string& path) {
  std::ifstream in(path);
  if (!in.good())
    return absl::NotFoundError(absl::StrCat("--authz-policy: cannot read '", path, "'"));
  std::stringstream text;
  text << in.rdbuf();
  return Parse(text.str(), path);
}

bool AuthzPolicy::Allows(absl::string_view identity, absl::string_view method) const {
  const size_t slash = method.find('/', 1);
  const absl::string_view service =
      slash == absl::string_view::npos ? method : method.substr(0, slash + 1);
  for (const Rule& rule : rules_) {
    if (!rule.any_identity && rule.identities.find(identity) == rule.identities.end()) continue;
    if (rule.any_method || rule.methods.find(method) != rule.methods.end() ||
        rule.services.find(service) != rule.services.end()) {
      return true;
    }
  }
  return false;
}

absl::StatusOr<std::shared_ptr<Authorizer>> Authorizer::Create(AuthorizerOptions options) {
  std::shared_ptr<Authorizer> authorizer(new Authorizer(std::move(options)));
  for (const std::string& method : authorizer->options_.guarded_methods) {
    authorizer->guarded_.insert(method);
  }
  if (!authorizer->options_.policy_path.empty()) {
    absl::StatusOr<AuthzPolicy> policy = AuthzPolicy::Load(authorizer->options_.policy_path);
    if (!policy.ok()) return policy.status();
    const auto [mtime_ns, size] = FileStamp(authorizer->options_.policy_path);
    MutexLock lock(&authorizer->mu_);
    if (mtime_ns >= 0) {
      authorizer->file_mtime_ns_ = mtime_ns;
      authorizer->file_size_ = size;
    }
    authorizer->policy_ = std::make_shared<const AuthzPolicy>(*std::move(policy));
  }
  authorizer->next_check_ns_.store(SteadyNowNs() + 1'000'000'000LL);
  return authorizer;
}

std::shared_ptr<const AuthzPolicy> Authorizer::policy() const {
  MutexLock lock(&mu_);
  return policy_;
}

void Authorizer::MaybeReload() {
  if (options_.policy_path.empty()) return;
  const int64_t now = SteadyNowNs();
  int64_t next = next_check_ns_.load(std::memory_order_relaxed);
  if (now < next) return;
  // One caller per second looks; the others go on with the policy in force.
  if (!next_check_ns_.compare_exchange_strong(next, now + 1'000'000'000LL)) return;
  const auto [mtime_ns, size] = FileStamp(options_.policy_path);
  {
    MutexLock lock(&mu_);
    if (mtime_ns == file_mtime_ns_ && size == file_size_) return;
    file_mtime_ns_ = mtime_ns;
    file_size_ = size;
  }
  absl::StatusOr<AuthzPolicy> policy = AuthzPolicy::Load(options_.policy_path);
  if (!policy.ok()) {
    std::fprintf(stderr, "%s: authorization policy not reloaded, the previous one stays: %s\n",
                 options_.name.c_str(), std::string(policy.status().message()).c_str());
    return;
  }
  std::fprintf(stderr, "%s: authorization policy reloaded from %s (%d rules)\n",
               options_.name.c_str(), options_.policy_path.c_str(), policy->rule_count());
  auto loaded = std::make_shared<const AuthzPolicy>(*std::move(policy));
  MutexLock lock(&mu_);
  policy_ = std::move(loaded);
}

grpc::Status Authorizer::Decide(const std::string& identity, absl::string_view method) {
  for (absl::string_view open : kOpenServices) {
    if (absl::StartsWith(method, open)) return grpc::Status::OK;
  }
  if (identity.empty()) {
    if (options_.refused_unauthenticated != nullptr) options_.refused_unauthenticated->Increment();
    grpc::Status refusal(grpc::StatusCode::UNAUTHENTICATED,
                         absl::StrCat("the client's certificate names no identity (no URI or DNS "
                                      "SAN): may not call ",
                                      method));
    if (options_.on_refused) options_.on_refused(identity, method, refusal);
    return refusal;
  }
  MaybeReload();
  const std::shared_ptr<const AuthzPolicy> in_force = policy();
  std::string why;
  if (in_force == nullptr) {
    if (guarded_.find(method) == guarded_.end()) return grpc::Status::OK;
    why = "no --authz-policy names who may";
  } else {
    if (in_force->Allows(identity, method)) return grpc::Status::OK;
    why = absl::StrCat("no rule of ", options_.policy_path, " allows it");
  }
  if (options_.refused_permission_denied != nullptr) {
    options_.refused_permission_denied->Increment();
  }
  grpc::Status refusal(grpc::StatusCode::PERMISSION_DENIED,
                       absl::StrCat("'", identity, "' may not call ", method, " (", why, ")"));
  if (options_.on_refused) options_.on_refused(identity, method, refusal);
  return refusal;
}

grpc::Status Authorizer::Process(const InputMetadata& auth_metadata, grpc::AuthContext* context,
                                 OutputMetadata*, OutputMetadata*) {
  auto path = auth_metadata.find(":path");
  const absl::string_view method =
      path == auth_metadata.end() ? absl::string_view()
                                  : absl::string_view(path->second.data(), path->second.size());
  return Decide(context != nullptr ? PeerIdentity(*context) : "", method);
}

namespace {
Mutex g_process_authorizer_mu;
std::shared_ptr<Authorizer>& ProcessAuthorizerLocked()
    ABSL_EXCLUSIVE_LOCKS_REQUIRED(g_process_authorizer_mu) {
  static auto* authorizer = new std::shared_ptr<Authorizer>();
  return *authorizer;
}
}  // namespace

void SetProcessAuthorizer(std::shared_ptr<Authorizer> authorizer) {
  MutexLock lock(&g_process_authorizer_mu);
  ProcessAuthorizerLocked() = std::move(authorizer);
}

grpc::Status AuthorizeAction(const grpc::ServerContextBase& context, absl::string_view action) {
  const std::string identity = CallerIdentity(context);
  if (identity.empty()) return grpc::Status::OK;
  std::shared_ptr<Authorizer> authorizer;
  {
    MutexLock lock(&g_process_authorizer_mu);
    authorizer = ProcessAuthorizerLocked();
  }
  return authorizer != nullptr ? authorizer->Decide(identity, action) : grpc::Status::OK;
}

}  // namespace vrc::rpc
