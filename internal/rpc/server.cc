#include "internal/rpc/server.h"

#include <fcntl.h>
#include <grpc/grpc.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/support/interceptor.h>
#include <grpcpp/support/server_interceptor.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "internal/common/check.h"
#include "internal/common/mutex.h"
#include "internal/metrics/metrics.h"
#include "internal/rpc/accept_guard.h"
#include "internal/rpc/audit.h"
#include "internal/rpc/authz.h"
#include "internal/rpc/process.h"
#include "prometheus/counter.h"

namespace vrc::rpc {
namespace {

// Threads gRPC may run beyond --threads: each open CheckStream (or other streaming call) holds a
// sync-server thread while it waits for its next message, and a sync server answers
// RESOURCE_EXHAUSTED when its thread quota is used up, so the quota leaves room for many idle
// streams. Concurrent CPU work is bounded by the services themselves (see collision_service.h).
constexpr int kStreamThreadHeadroom = 256;

// Self-pipe for SIGTERM/SIGINT: the handler only writes a byte; a watcher thread reads it.
int g_signal_pipe[2] = {-1, -1};

// RunServer's exposer, left running until the process exits; a global keeps it reachable (no
// leak report from LeakSanitizer). Volatile: the global is never read, and without it the
// optimiser drops the store (and LeakSanitizer then reports the exposer).
metrics::MetricsExposer* volatile g_exposer_left_to_exit = nullptr;

extern "C" void OnTerminationSignal(int signal_number) {
  const int saved_errno = errno;
  const char byte = static_cast<char>(signal_number);
  [[maybe_unused]] ssize_t n = write(g_signal_pipe[1], &byte, 1);
  errno = saved_errno;
}

// grpc.health.v1.Health as a sync service. gRPC's default health service runs on its own
// completion queue and thread; with it enabled every other unary call on a sync server took
// 15-25 us longer on loopback here (a second CQ polls the same connections), so the servers
// answer health themselves. Watch streams the status on every change until the server stops.
class HealthService final : public grpc::health::v1::Health::Service {
 public:
  using Response = grpc::health::v1::HealthCheckResponse;

  void Set(const std::string& service, bool serving) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    if (shut_down_) return;
    statuses_[service] = serving ? Response::SERVING : Response::NOT_SERVING;
    ++version_;
    cv_.NotifyAll();
  }
  // Every service NOT_SERVING for good, and open Watch streams end.
  void Shutdown() ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    for (auto& [name, status] : statuses_) status = Response::NOT_SERVING;
    shut_down_ = true;
    ++version_;
    cv_.NotifyAll();
  }

  grpc::Status Check(grpc::ServerContext*, const grpc::health::v1::HealthCheckRequest* request,
                     Response* response) override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    auto it = statuses_.find(request->service());
    if (it == statuses_.end()) {
      return grpc::Status(grpc::StatusCode::NOT_FOUND,
                          absl::StrCat("unknown service '", request->service(), "'"));
    }
    response->set_status(it->second);
    return grpc::Status::OK;
  }

  grpc::Status Watch(grpc::ServerContext* context,
                     const grpc::health::v1::HealthCheckRequest* request,
                     grpc::ServerWriter<Response>* writer) override ABSL_LOCKS_EXCLUDED(mu_) {
    uint64_t seen = 0;
    bool first = true;
    Response::ServingStatus last = Response::UNKNOWN;
    while (true) {
      Response response;
      bool done = false;
      {
        MutexLock lock(&mu_);
        const auto until =
            std::chrono::steady_clock::now() + std::chrono::milliseconds(first ? 0 : 200);
        while (version_ == seen) {
          if (!cv_.WaitUntil(&mu_, until)) break;
        }
        seen = version_;
        auto it = statuses_.find(request->service());
        response.set_status(it == statuses_.end() ? Response::SERVICE_UNKNOWN : it->second);
        done = shut_down_;
      }
      if (first || response.status() != last) {
        if (!writer->Write(response)) return grpc::Status::OK;
        last = response.status();
        first = false;
      }
      if (done) return grpc::Status::OK;
      if (context->IsCancelled()) return grpc::Status::CANCELLED;
    }
  }

 private:
  Mutex mu_;
  CondVar cv_;
  std::map<std::string, Response::ServingStatus> statuses_ ABSL_GUARDED_BY(mu_);
  uint64_t version_ ABSL_GUARDED_BY(mu_) = 0;
  bool shut_down_ ABSL_GUARDED_BY(mu_) = false;
};

// The calls in flight (Server::calls_in_flight), counted by an interceptor on every call.
struct CallCount {
  std::atomic<int64_t> in_flight{0};
  std::atomic<uint64_t> started{0};  // ever; Wait's quiet time restarts when it changes
};

// One per call. gRPC creates it when a call is matched to a method, also for an async request
// that the shutdown ends without a call (no hook runs then), so the call counts from its first
// hook (POST_RECV_INITIAL_METADATA, before the handler sees the call and before any other
// operation of it) until the call's ServerContext destroys it.
class CountingInterceptor final : public grpc::experimental::Interceptor {
 public:
  explicit CountingInterceptor(CallCount* count) : count_(count) {}
  ~CountingInterceptor() override {
    if (counted_.load(std::memory_order_relaxed)) count_->in_flight.fetch_sub(1);
  }
  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    // A relaxed load per hook after the first (every message's read and write pass here).
    if (!counted_.load(std::memory_order_relaxed) && !counted_.exchange(true)) {
      count_->in_flight.fetch_add(1);
      count_->started.fetch_add(1);
    }
    methods->Proceed();
  }

 private:
  CallCount* const count_;
  std::atomic<bool> counted_{false};
};

class CountingInterceptorFactory final
    : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  explicit CountingInterceptorFactory(CallCount* count) : count_(count) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo*) override {
    return new CountingInterceptor(count_);
  }

 private:
  CallCount* const count_;
};

}  // namespace

void ServerFlags::Register(cli::FlagSet* flags) {
  flags->Add("listen", &listen, "gRPC address HOST:PORT (port 0: pick a free port, printed)");
  flags->Add("metrics-listen", &metrics_listen,
             "Prometheus /metrics address HOST:PORT (port 0: pick one, printed), or none");
  flags->Add("health-listen", &health_listen,
             "plaintext port serving only grpc.health.v1 HOST:PORT (for probes without a client "
             "certificate; port 0: pick one, printed), or none");
  flags->Add("threads", &threads, "worker threads (0: one per core)");
  flags->Add("shutdown-grace-s", &shutdown_grace_s,
             "on SIGTERM, seconds in-flight calls get before they are cancelled");
  flags->Add("poll-strategy", &poll_strategy,
             "gRPC polling engine: poll, epoll1, or empty for gRPC's default (GRPC_POLL_STRATEGY)");
  flags->Add("memory-quota-mib", &memory_quota_mib,
             "gRPC transport memory bound (MiB, >= twice the largest message)");
  tls.Register(flags);
  flags->Add("authz-policy", &authz_policy,
             "authorization policy file (YAML rules: identities -> methods; reloaded on change)");
}

std::optional<int> ParseServerArgs(absl::string_view program, cli::FlagSet* flags,
                                   const ServerFlags& server_flags,
                                   const std::vector<std::string>& args) {
  absl::Status s = flags->Parse(args);
  if (s.ok()) s = ConfigureProcess(server_flags.poll_strategy);
  if (s.ok() && flags->help_requested()) {
    std::cout << flags->Help();
    return 0;
  }
  if (s.ok()) s = flags->ExpectNoPositional();
  if (s.ok()) s = server_flags.tls.Validate(/*server=*/true);
  if (s.ok() && server_flags.tls.plaintext && !server_flags.authz_policy.empty()) {
    s = absl::InvalidArgumentError(
        "--authz-policy needs TLS: in --plaintext there are no identities");
  }
  // The server's certificate is also its identity as a client (the planner's channels to its
  // pods and the machine box).
  if (s.ok()) s = ConfigureClientTransport(server_flags.tls);
  if (!s.ok()) {
    std::fprintf(stderr, "%s: %s\n", std::string(program).c_str(),
                 std::string(s.message()).c_str());
    return 2;
  }
  return std::nullopt;
}

int ServerFlags::ResolvedThreads() const {
  if (threads > 0) return threads;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

struct Server::Impl {
  std::unique_ptr<metrics::MetricsExposer> exposer;
  // vrc_server_connections_refused_total{reason}: the accept guard's refusals (accept_guard.h).
  prometheus::Counter* refused_for_headroom = nullptr;
  prometheus::Counter* refused_out_of_descriptors = nullptr;
  HealthService health;
  // --health-listen: a plaintext server with `health` alone (null without). Declared after
  // `health`, which it serves, so that it is destroyed first.
  std::unique_ptr<grpc::Server> health_server;
  int health_port = 0;
  CallCount calls;                  // outlives the gRPC server (server_ is destroyed before impl_)
  std::shared_ptr<AuditLog> audit;  // the same (its authorizer hook holds it too)
  Mutex mu;
  CondVar cv;
  bool stop_requested ABSL_GUARDED_BY(mu) = false;
  int stop_signal ABSL_GUARDED_BY(mu) = 0;    // the signal that asked for the stop, 0 for Stop()
  bool stopping ABSL_GUARDED_BY(mu) = false;  // Wait started the drain thread
  bool shutdown_began ABSL_GUARDED_BY(mu) = false;  // the drain thread calls gRPC's Shutdown
  bool drained ABSL_GUARDED_BY(mu) = false;     // gRPC's Shutdown and Wait returned, queues stopped
  bool wait_ended ABSL_GUARDED_BY(mu) = false;  // a Wait returned
  // Not guarded: started by the first Wait (under mu) and joined by ~Server after Wait returned.
  std::thread drain_thread;
  bool signals_installed ABSL_GUARDED_BY(mu) = false;
  // The rest is not guarded: set by Start before any other thread sees the server, and then
  // touched only by the thread that owns each (Wait after its unlock, the drain thread).
  struct sigaction old_term {};
  struct sigaction old_int {};
  struct sigaction old_usr1 {};
  std::thread signal_watcher;
  // The async methods' completion queues, one thread each.
  std::vector<std::unique_ptr<grpc::ServerCompletionQueue>> queues;
  std::vector<std::thread> queue_threads;

  // Hands every tag of `queue` to its AsyncTag until the queue is shut down and empty: the body
  // of a queue's thread, and the drain of a queue that never got one.
  static void ServeQueue(grpc::ServerCompletionQueue* queue) {
    void* tag;
    bool ok;
    while (queue->Next(&tag, &ok)) static_cast<AsyncTag*>(tag)->Proceed(ok);
  }

  // After the gRPC server stopped (or failed to start): every queue shut down and drained.
  void StopQueues() {
    for (auto& queue : queues) queue->Shutdown();
    for (std::thread& thread : queue_threads) thread.join();
    // A server that failed to start has queues without threads: drained here. (Next on a queue a
    // thread drained returns false at once.)
    if (queue_threads.empty()) {
      for (auto& queue : queues) ServeQueue(queue.get());
    }
    queue_threads.clear();
    queues.clear();
  }
};

Server::Server(ServerOptions options)
    : options_(std::move(options)), impl_(std::make_unique<Impl>()) {}

absl::StatusOr<std::unique_ptr<Server>> Server::Start(ServerOptions options) {
  const ServerFlags& f = options.flags;
  std::string host;
  int requested_port = 0;
  if (absl::Status s = metrics::ParseHostPort(f.listen, "--listen", &host, &requested_port);
      !s.ok()) {
    return s;
  }
  std::string health_host;
  if (f.health_listen != "none") {
    int health_requested_port = 0;
    if (absl::Status s = metrics::ParseHostPort(f.health_listen, "--health-listen", &health_host,
                                                &health_requested_port);
        !s.ok()) {
      return s;
    }
  }
  if (f.threads < 0) {
    return absl::InvalidArgumentError(absl::StrCat("--threads must be >= 0, got ", f.threads));
  }
  if (!(f.shutdown_grace_s >= 0) || f.shutdown_grace_s > 3600) {
    return absl::InvalidArgumentError(
        absl::StrCat("--shutdown-grace-s must be in [0, 3600], got ", f.shutdown_grace_s));
  }
  const int64_t min_quota_mib =
      (2 * static_cast<int64_t>(options.max_message_bytes) + (1 << 20) - 1) >> 20;
  if (f.memory_quota_mib < min_quota_mib || f.memory_quota_mib > (1 << 20)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--memory-quota-mib must be in [", min_quota_mib, ", ", 1 << 20,
                     "] (at least twice the largest message, ", options.max_message_bytes,
                     " bytes), got ", f.memory_quota_mib));
  }
  if (absl::Status s = f.tls.Validate(/*server=*/true); !s.ok()) return s;
  if (f.tls.plaintext && !f.authz_policy.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--authz-policy ", f.authz_policy,
        " needs TLS (--tls-cert, --tls-key, --tls-ca): in --plaintext there are no identities"));
  }
  if (options.registry == nullptr) options.registry = std::make_shared<prometheus::Registry>();
  std::shared_ptr<AuditLog> audit;
  if (!options.audited_methods.empty()) {
    absl::StatusOr<std::unique_ptr<AuditLog>> opened = AuditLog::Open(
        options.name, options.audit_log_path, options.audited_methods, *options.registry);
    if (!opened.ok()) return opened.status();
    audit = *std::move(opened);
  }
  std::shared_ptr<grpc::ServerCredentials> credentials;
  if (f.tls.plaintext) {
    credentials = grpc::InsecureServerCredentials();
  } else {
    absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> tls = MakeServerCredentials(f.tls);
    if (!tls.ok()) return tls.status();
    auto& refused = prometheus::BuildCounter()
                        .Name("vrc_server_calls_refused_total")
                        .Help(
                            "Calls refused before their handler: reason unauthenticated (the "
                            "client certificate names no identity) or permission_denied (the "
                            "authorization policy does not allow the identity the method)")
                        .Register(*options.registry);
    absl::StatusOr<std::shared_ptr<Authorizer>> authorizer = Authorizer::Create({
        .name = options.name,
        .policy_path = f.authz_policy,
        .guarded_methods = options.guarded_methods,
        .refused_unauthenticated = &refused.Add({{"reason", "unauthenticated"}}),
        .refused_permission_denied = &refused.Add({{"reason", "permission_denied"}}),
        .on_refused =
            audit == nullptr
                ? nullptr
                : std::function<void(const std::string&, absl::string_view, const grpc::Status&)>(
                      [audit](const std::string& identity, absl::string_view method,
                              const grpc::Status& status) {
                        if (audit->Audits(method)) audit->Record(identity, method, status);
                      }),
    });
    if (!authorizer.ok()) return authorizer.status();
    credentials = *std::move(tls);
    SetProcessAuthorizer(*authorizer);
    credentials->SetAuthMetadataProcessor(*std::move(authorizer));
  }

  if (absl::Status s = InstallAcceptGuard(); !s.ok()) return s;

  std::unique_ptr<Server> server(new Server(std::move(options)));
  const ServerOptions& o = server->options_;
  {
    auto& refused = prometheus::BuildCounter()
                        .Name("vrc_server_connections_refused_total")
                        .Help(
                            "Connections closed at accept by the accept guard: reason "
                            "descriptor_headroom (the last descriptors below the limit are "
                            "kept free) or out_of_descriptors (taken off the backlog with the "
                            "reserve descriptor)")
                        .Register(*o.registry);
    server->impl_->refused_for_headroom = &refused.Add({{"reason", "descriptor_headroom"}});
    server->impl_->refused_out_of_descriptors = &refused.Add({{"reason", "out_of_descriptors"}});
    SetAcceptGuardCounters(server->impl_->refused_for_headroom,
                           server->impl_->refused_out_of_descriptors);
  }
  absl::StatusOr<std::unique_ptr<metrics::MetricsExposer>> exposer =
      metrics::MetricsExposer::Start(o.flags.metrics_listen, o.registry);
  if (!exposer.ok()) return exposer.status();
  server->impl_->exposer = *std::move(exposer);

  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int bound_port = 0;
  builder.AddListeningPort(o.flags.listen, credentials, &bound_port);
  for (const ServiceEntry& entry : o.services) {
    VRC_CHECK(entry.service != nullptr) << "ServerOptions.services: null service";
    builder.RegisterService(entry.service);
  }
  builder.RegisterService(&server->impl_->health);
  builder.SetMaxReceiveMessageSize(o.max_message_bytes);
  builder.SetMaxSendMessageSize(o.max_message_bytes);
  builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_MS, o.max_connection_age_ms);
  builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_GRACE_MS, o.max_connection_age_grace_ms);
  // Sync server: one completion queue; a call runs on the thread that picked it up while another
  // thread polls. Up to --threads + 1 idle threads stay polling, so that a steady load of
  // --threads concurrent calls creates no threads (with a maximum of 1, every call spawned one).
  const int threads = o.flags.ResolvedThreads();
  builder.SetSyncServerOption(grpc::ServerBuilder::SyncServerOption::NUM_CQS, 1);
  builder.SetSyncServerOption(grpc::ServerBuilder::SyncServerOption::MIN_POLLERS, 1);
  builder.SetSyncServerOption(grpc::ServerBuilder::SyncServerOption::MAX_POLLERS, threads + 1);
  grpc::ResourceQuota quota(absl::StrCat(o.name, "-quota"));
  quota.SetMaxThreads(threads + kStreamThreadHeadroom);
  quota.Resize(static_cast<size_t>(o.flags.memory_quota_mib) << 20);
  builder.SetResourceQuota(quota);
  // Memory per client. gRPC's BDP probe grows a connection's receive windows to what the link
  // carries, so a client that writes on streams and never reads the answers could make the server
  // hold as much as it sent. With the probe off each stream's window stays at 64 KiB, and the
  // stream handlers read a stream's next message only after its answer is written. The check
  // streams carry one step (a few KiB) per round trip and gain nothing from larger windows. The
  // README's "Under abuse" table has the measurements.
  builder.AddChannelArgument(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, kMaxConcurrentStreamsPerConnection);
  // The count Wait ends the stop on. With an interceptor, each operation's completion makes one
  // more (empty) batch round trip through gRPC's core, on the same thread and queue: no syscall
  // (strace on collisiond: 1.1 poll, 1.3 recvmsg, 1.3 sendmsg per stream message, as without),
  // but about 4,400 more instructions per stream message (a read and a write; callgrind on the
  // pod: 44.1 k -> 48.5 k at 1 configuration per message, 310 k -> 315 k at 26).
  std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> creators;
  creators.push_back(std::make_unique<CountingInterceptorFactory>(&server->impl_->calls));
  if (audit != nullptr) creators.push_back(audit->InterceptorFactory());
  server->impl_->audit = std::move(audit);
  builder.experimental().SetInterceptorCreators(std::move(creators));
  // One queue per thread (not one queue for all threads): a call's operations then complete on
  // the thread that holds its state, and an idle thread is not woken for another's message.
  Impl& impl = *server->impl_;
  if (!o.async_methods.empty()) {
    for (int i = 0; i < threads; ++i) impl.queues.push_back(builder.AddCompletionQueue());
  }

  server->server_ = builder.BuildAndStart();
  if (server->server_ == nullptr || bound_port == 0) {
    if (server->server_ != nullptr) server->server_->Shutdown();
    impl.StopQueues();
    return absl::UnavailableError(
        absl::StrCat("--listen: cannot listen on ", o.flags.listen, " (address in use?)"));
  }
  for (AsyncMethod* method : o.async_methods) {
    VRC_CHECK(method != nullptr) << "ServerOptions.async_methods: null method";
    for (auto& queue : impl.queues) method->Listen(queue.get());
  }
  for (auto& queue : impl.queues) {
    impl.queue_threads.emplace_back(&Impl::ServeQueue, queue.get());
  }
  if (absl::Status s = BoundConnectionsOn(bound_port); !s.ok()) {
    std::fprintf(stderr, "%s: %s\n", o.name.c_str(), std::string(s.message()).c_str());
  }
  server->port_ = bound_port;
  server->address_ = absl::StrCat(host, ":", bound_port);
  if (o.flags.health_listen != "none") {
    // Plaintext on purpose: it answers probes that present no certificate, and serves nothing
    // but the health statuses (no interceptor, no authorizer: there is no other method to guard).
    // Few threads: a probe's Check takes microseconds.
    grpc::ServerBuilder health_builder;
    int health_port = 0;
    health_builder.AddListeningPort(o.flags.health_listen, grpc::InsecureServerCredentials(),
                                    &health_port);
    health_builder.RegisterService(&impl.health);
    health_builder.SetSyncServerOption(grpc::ServerBuilder::SyncServerOption::MAX_POLLERS, 2);
    impl.health_server = health_builder.BuildAndStart();
    if (impl.health_server == nullptr || health_port == 0) {
      if (impl.health_server != nullptr) impl.health_server->Shutdown();
      server->server_->Shutdown();
      impl.StopQueues();
      return absl::UnavailableError(absl::StrCat("--health-listen: cannot listen on ",
                                                 o.flags.health_listen, " (address in use?)"));
    }
    impl.health_port = health_port;
    if (absl::Status s = BoundConnectionsOn(health_port); !s.ok()) {
      std::fprintf(stderr, "%s: %s\n", o.name.c_str(), std::string(s.message()).c_str());
    }
  }

  for (const ServiceEntry& entry : o.services) server->impl_->health.Set(entry.full_name, true);
  server->impl_->health.Set("", true);

  if (o.handle_signals) {
    VRC_CHECK(g_signal_pipe[0] < 0) << "only one Server may handle signals at a time";
    VRC_CHECK(pipe2(g_signal_pipe, O_CLOEXEC) == 0) << "pipe2 failed";
    struct sigaction action {};
    action.sa_handler = OnTerminationSignal;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESTART;
    sigaction(SIGTERM, &action, &impl.old_term);
    sigaction(SIGINT, &action, &impl.old_int);
    if (o.on_halt_signal) sigaction(SIGUSR1, &action, &impl.old_usr1);
    {
      MutexLock lock(&impl.mu);  // no other thread yet; for the analysis
      impl.signals_installed = true;
    }
    Server* self = server.get();
    impl.signal_watcher = std::thread([self] {
      // The signals may be blocked in every other thread (the machine box blocks them at start):
      // this thread takes them.
      sigset_t termination;
      sigemptyset(&termination);
      sigaddset(&termination, SIGTERM);
      sigaddset(&termination, SIGINT);
      if (self->options_.on_halt_signal) sigaddset(&termination, SIGUSR1);
      pthread_sigmask(SIG_UNBLOCK, &termination, nullptr);
      char byte = 0;
      ssize_t n;
      for (;;) {
        do {
          n = read(g_signal_pipe[0], &byte, 1);
        } while (n < 0 && errno == EINTR);
        if (n != 1 || byte != SIGUSR1) break;
        std::fprintf(stderr, "%s: SIGUSR1: halting\n", self->options_.name.c_str());
        self->options_.on_halt_signal();
      }
      {
        MutexLock lock(&self->impl_->mu);
        if (!self->impl_->stop_requested) self->impl_->stop_signal = n == 1 ? byte : 0;
      }
      self->Stop();
    });
  }

  if (o.flags.tls.plaintext) {
    std::fprintf(stderr,
                 "%s: plaintext (--plaintext): no transport security, no client identities\n",
                 o.name.c_str());
  } else {
    std::fprintf(stderr, "%s: mutual TLS (certificate %s, clients of CA %s), %s\n", o.name.c_str(),
                 o.flags.tls.cert.c_str(), o.flags.tls.ca.c_str(),
                 !o.flags.authz_policy.empty()
                     ? absl::StrCat("authorization policy ", o.flags.authz_policy).c_str()
                 : o.guarded_methods.empty()
                     ? "no authorization policy: every client of the CA may call every method"
                     : "no authorization policy: every client of the CA may call every method but "
                       "the guarded ones, which no one may");
  }
  if (o.print_addresses) {
    std::printf("%s listening on %s\n", o.name.c_str(), server->address_.c_str());
    if (server->impl_->exposer->enabled()) {
      std::printf("%s metrics on %s\n", o.name.c_str(), server->impl_->exposer->address().c_str());
    }
    if (server->impl_->health_server != nullptr) {
      std::printf("%s health on %s:%d\n", o.name.c_str(), health_host.c_str(),
                  server->impl_->health_port);
    }
    std::fflush(stdout);
  }
  return server;
}

int Server::metrics_port() const { return impl_->exposer != nullptr ? impl_->exposer->port() : 0; }

int Server::health_port() const { return impl_->health_port; }

int64_t Server::calls_in_flight() const { return impl_->calls.in_flight.load(); }

bool Server::drained() const {
  MutexLock lock(&impl_->mu);
  return impl_->drained;
}

void Server::Stop() {
  MutexLock lock(&impl_->mu);
  impl_->stop_requested = true;
  impl_->cv.NotifyAll();
}

absl::Status Server::Wait() {
  Impl& impl = *impl_;
  // Lock and Unlock by hand (the lock is let go around before_drain and at the end).
  impl.mu.Lock();
  while (!impl.stop_requested) impl.cv.Wait(&impl.mu);
  if (impl.wait_ended) {
    impl.mu.Unlock();
    return absl::OkStatus();
  }
  const auto grace =
      std::chrono::microseconds(static_cast<int64_t>(options_.flags.shutdown_grace_s * 1e6));
  if (!impl.stopping) {
    impl.stopping = true;
    if (options_.before_drain) {
      // Without the lock: the hook may take a while (the box brings its arm to rest), and
      // Stop(), drained() and the calls go on meanwhile.
      const int signal_number = impl.stop_signal;
      impl.mu.Unlock();
      options_.before_drain(signal_number);
      impl.mu.Lock();
    }
    // Report NOT_SERVING first (probes and health-checking clients move away), then stop
    // accepting calls and give those in flight the grace period; Shutdown cancels what is left
    // after it. gRPC's Shutdown and Wait return only once every client connection closed too, so
    // they run on a thread of their own and this Wait watches the calls.
    impl.health.Shutdown();
    const auto deadline = std::chrono::system_clock::now() + grace;
    impl.drain_thread = std::thread([this, deadline] {
      {
        MutexLock l(&impl_->mu);
        impl_->shutdown_began = true;
        impl_->cv.NotifyAll();
      }
      server_->Shutdown(deadline);
      server_->Wait();
      impl_->StopQueues();
      // The health port said NOT_SERVING through the drain (a probe then sees the pod leave,
      // not a refused connection); it closes with the rest.
      if (impl_->health_server != nullptr) {
        impl_->health_server->Shutdown(std::chrono::system_clock::now());
        impl_->health_server->Wait();
      }
      MutexLock l(&impl_->mu);
      impl_->drained = true;
      impl_->cv.NotifyAll();
    });
  }
  // The quiet time starts when the drain thread is about to call gRPC's Shutdown (the moment it
  // stops accepting calls is inside that blocking call, microseconds later).
  while (!impl.shutdown_began) impl.cv.Wait(&impl.mu);

  // Real time (steady_clock), not an injected Clock: the bounds are about gRPC's own drain, which
  // runs on real time. The count is polled: its hot path (the interceptor) only touches atomics.
  const auto began = std::chrono::steady_clock::now();
  const auto give_up = began + grace + std::chrono::milliseconds(kStopMarginMs);
  auto quiet_since = began;
  uint64_t started_seen = impl.calls.started.load();
  while (!impl.drained) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= give_up) break;
    const uint64_t started = impl.calls.started.load();
    if (impl.calls.in_flight.load() > 0 || started != started_seen) {
      started_seen = started;
      quiet_since = now;
    } else if (now - quiet_since >= std::chrono::milliseconds(kStopQuietMs)) {
      break;  // only idle connections hold gRPC's drain
    }
    impl.cv.WaitFor(&impl.mu, std::chrono::milliseconds(10));
  }
  impl.wait_ended = true;
  const bool release_signals = impl.signals_installed;
  impl.signals_installed = false;
  impl.mu.Unlock();

  if (release_signals) {
    sigaction(SIGTERM, &impl.old_term, nullptr);
    sigaction(SIGINT, &impl.old_int, nullptr);
    if (options_.on_halt_signal) sigaction(SIGUSR1, &impl.old_usr1, nullptr);
    OnTerminationSignal(0);  // wakes the watcher if no signal came
    impl.signal_watcher.join();
    close(g_signal_pipe[0]);
    close(g_signal_pipe[1]);
    g_signal_pipe[0] = g_signal_pipe[1] = -1;
  }
  return absl::OkStatus();
}

Server::~Server() {
  if (server_ != nullptr) {
    Stop();
    (void)Wait();
    impl_->drain_thread.join();  // gRPC's drain: until the last connection closed, or the grace
  }
  ClearAcceptGuardCounters(impl_->refused_for_headroom, impl_->refused_out_of_descriptors);
}

absl::Status RunServer(ServerOptions options) {
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(std::move(options));
  if (!server.ok()) return server.status();
  absl::Status status = (*server)->Wait();
  const ServerOptions& o = (*server)->options_;
  const bool drained = (*server)->drained();
  if (!drained) {
    // Nothing of ours is left to finish: only idle client connections (or handlers that ignored
    // their cancellation) hold gRPC's drain thread, and the destructors would race with it.
    if (const int64_t left = (*server)->calls_in_flight(); left > 0) {
      std::fprintf(stderr, "%s: %lld call(s) still running after the grace period\n",
                   o.name.c_str(), static_cast<long long>(left));
    }
  }
  if (status.ok() && o.after_stop) status = o.after_stop(drained);
  if (!drained) {
    if (!status.ok()) {
      std::fprintf(stderr, "%s: %s\n", o.name.c_str(), std::string(status.message()).c_str());
    }
    std::fflush(nullptr);
    std::_Exit(status.ok() ? 0 : 1);
  }
  g_exposer_left_to_exit = (*server)->impl_->exposer.release();
  return status;
}

}  // namespace vrc::rpc
