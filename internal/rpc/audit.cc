#include "internal/rpc/audit.h"

#include <grpcpp/support/interceptor.h>

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "internal/rpc/tls.h"
#include "nlohmann/json.hpp"

namespace vrc::rpc {
namespace {

const char* CodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK:
      return "OK";
    case grpc::StatusCode::CANCELLED:
      return "CANCELLED";
    case grpc::StatusCode::UNKNOWN:
      return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT:
      return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND:
      return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS:
      return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED:
      return "PERMISSION_DENIED";
    case grpc::StatusCode::UNAUTHENTICATED:
      return "UNAUTHENTICATED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION:
      return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED:
      return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE:
      return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED:
      return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL:
      return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE:
      return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS:
      return "DATA_LOSS";
    default:
      return "UNKNOWN";
  }
}

class AuditInterceptor final : public grpc::experimental::Interceptor {
 public:
  AuditInterceptor(AuditLog* log, grpc::experimental::ServerRpcInfo* info)
      : log_(log), info_(info) {}
  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(
            grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS)) {
      const grpc::ServerContextBase* context = info_->server_context();
      log_->Record(context != nullptr ? CallerIdentity(*context) : "", info_->method(),
                   methods->GetSendStatus());
    }
    methods->Proceed();
  }

 private:
  AuditLog* const log_;
  grpc::experimental::ServerRpcInfo* const info_;
};

class AuditInterceptorFactory final : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  explicit AuditInterceptorFactory(AuditLog* log) : log_(log) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override {
    if (info->method() == nullptr || !log_->Audits(info->method())) return nullptr;
    return new AuditInterceptor(log_, info);
  }

 private:
  AuditLog* const log_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<AuditLog>> AuditLog::Open(std::string server_name,
                                                         const std::string& path,
                                                         std::vector<std::string> methods,
                                                         prometheus::Registry& registry) {
  std::unique_ptr<AuditLog> log(new AuditLog());
  log->server_name_ = std::move(server_name);
  for (std::string& method : methods) log->methods_.insert(std::move(method));
  MutexLock lock(&log->mu_);
  if (path.empty()) {
    log->out_ = stderr;
  } else {
    log->out_ = std::fopen(path.c_str(), "ae");
    if (log->out_ == nullptr) {
      return absl::NotFoundError(absl::StrCat("--audit-log: cannot open '", path, "'"));
    }
    log->owns_out_ = true;
  }
  log->counters_ = &prometheus::BuildCounter()
                        .Name("vrc_audit_commands_total")
                        .Help(
                            "Audited commands (the calls that move the arm or change its "
                            "state), by method and outcome (gRPC status code name)")
                        .Register(registry);
  return log;
}

AuditLog::~AuditLog() {
  MutexLock lock(&mu_);
  if (owns_out_ && out_ != nullptr) std::fclose(out_);
}

void AuditLog::Record(absl::string_view identity, absl::string_view method,
                      const grpc::Status& status) {
  const char* outcome = CodeName(status.error_code());
  const nlohmann::json line = {
      {"time", absl::FormatTime("%Y-%m-%dT%H:%M:%E6SZ", absl::Now(), absl::UTCTimeZone())},
      {"server", server_name_},
      {"identity", std::string(identity)},
      {"method", std::string(method)},
      {"outcome", outcome},
      {"message", status.error_message()},
  };
  // Replacement of invalid UTF-8 (a message quoting a client's bytes) instead of a throw.
  const std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  const size_t slash = method.rfind('/');
  counters_
      ->Add({{"method",
              std::string(slash == absl::string_view::npos ? method : method.substr(slash + 1))},
             {"outcome", outcome}})
      .Increment();
  MutexLock lock(&mu_);
  std::fprintf(out_, "%s\n", text.c_str());
  std::fflush(out_);
}

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>
AuditLog::InterceptorFactory() {
  return std::make_unique<AuditInterceptorFactory>(this);
}

}  // namespace vrc::rpc
