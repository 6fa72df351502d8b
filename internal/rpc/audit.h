// The audit trail of a server's commands (issue 14, item 3): every call of an audited method
// (the machine box's: ExecuteTrajectory, StreamSetpoints, Stop, Pause, Resume,
// SetSpeedOverride, Reset) is written as one JSON line when its status goes out, and counted:
//   {"time":"2026-12-21T20:55:01.123456Z","server":"machinebox","identity":"spiffe://vrc/planner",
//    "method":"/vrc.v1.MachineBoxService/Stop","outcome":"OK","message":""}
// `identity` is the caller's certificate identity (tls.h), "" in plaintext; `outcome` the gRPC
// status code's name. Calls the authorization policy refused (authz.h: they never reach a
// handler) are written the same way, outcome PERMISSION_DENIED or UNAUTHENTICATED.
// Counter: vrc_audit_commands_total{method="Stop",outcome="OK"}.
//
// Thread-safety: Record is thread-safe (one line per write, under a lock, flushed).
#pragma once

#include <grpcpp/support/server_interceptor.h>

#include <cstdio>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "internal/common/mutex.h"
#include "prometheus/counter.h"
#include "prometheus/registry.h"

namespace vrc::rpc {

class AuditLog {
 public:
  // Appends to `path` ("": stderr). NOT_FOUND naming the path when it cannot be opened.
  // `methods`: the audited full method names.
  static absl::StatusOr<std::unique_ptr<AuditLog>> Open(std::string server_name,
                                                        const std::string& path,
                                                        std::vector<std::string> methods,
                                                        prometheus::Registry& registry);
  ~AuditLog();
  AuditLog(const AuditLog&) = delete;
  AuditLog& operator=(const AuditLog&) = delete;

  bool Audits(absl::string_view method) const { return methods_.count(method) > 0; }
  // Writes and counts one call's line (any method; the caller filters with Audits).
  void Record(absl::string_view identity, absl::string_view method, const grpc::Status& status)
      ABSL_LOCKS_EXCLUDED(mu_);

  // The server interceptor that records the audited methods' calls as their status goes out.
  std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> InterceptorFactory();

 private:
  AuditLog() = default;
  std::string server_name_;
  std::set<std::string, std::less<>> methods_;
  prometheus::Family<prometheus::Counter>* counters_ = nullptr;
  Mutex mu_;
  std::FILE* out_ ABSL_GUARDED_BY(mu_) = nullptr;
  bool owns_out_ = false;
};

}  // namespace vrc::rpc
