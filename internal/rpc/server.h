// The bootstrap every vrc server shares (collisiond, planner, machinebox): flags, a gRPC server
// with health checking (grpc.health.v1, answered by a sync service of its own), reflection, message
// size limits, a maximum connection age, a sync thread pool and, for methods on the async API,
// completion-queue threads (async_method.h); a Prometheus exposer on its own
// port; and a graceful stop on SIGTERM/SIGINT.
//
//   rpc::ServerFlags server_flags{.listen = "127.0.0.1:50051", .metrics_listen = "127.0.0.1:9151"};
//   server_flags.Register(&flags);                       // --listen --metrics-listen --threads ...
//   ... parse flags, load the model ...
//   auto registry = std::make_shared<prometheus::Registry>();
//   MyServiceImpl service(..., registry.get());          // builds its metric families
//   rpc::ServerOptions options{.name = "collisiond", .flags = server_flags, .registry = registry};
//   options.services.push_back({&service, vrc::v1::CollisionService::service_full_name()});
//   absl::Status s = rpc::RunServer(options);            // returns OK after SIGTERM: exit 0
//
// On start it prints one line per bound address to stdout and flushes, for scripts and tests:
//   collisiond listening on 127.0.0.1:50051
//   collisiond metrics on 127.0.0.1:9151          (no line with --metrics-listen none)
//   collisiond health on 127.0.0.1:8086           (only with --health-listen)
// and on stderr one line on its transport: "collisiond: mutual TLS (...)" or, with --plaintext,
// "collisiond: plaintext (--plaintext): no transport security, no client identities".
// Refused calls (authz.h) are counted in vrc_server_calls_refused_total{reason}.
// then serves until SIGTERM or SIGINT (or Server::Stop()): health turns NOT_SERVING, the gRPC
// server stops accepting calls and gives those in flight the grace period to finish; calls still
// running then are cancelled (handlers see ServerContext::IsCancelled()). The stop ends as soon as
// no call is left in flight: a client that merely keeps an idle channel open (every planner holds
// one to its pods) does not hold it (see Server::Wait). RunServer/Wait return OK.
//
// Default addresses (loopback; containers pass --listen 0.0.0.0:PORT): collisiond 50051 / 9151,
// planner 50052 / 9152, machinebox 50053 / 9153.
#pragma once

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "internal/cli/flags.h"
#include "internal/rpc/async_method.h"
#include "internal/rpc/channel.h"
#include "internal/rpc/tls.h"
#include "prometheus/registry.h"

namespace vrc::rpc {

// Connections are closed (GOAWAY) after this age so that clients re-resolve DNS and new pods get
// traffic; calls running at that moment get the grace period to finish.
inline constexpr int kMaxConnectionAgeMs = 30'000;
inline constexpr int kMaxConnectionAgeGraceMs = 10'000;
// Server::Wait: how long no call may have been in flight before the stop counts as done (a call
// gRPC matched just before the stop is counted when a thread takes it up, a moment later), and
// how long after the grace period Wait still waits for cancelled calls to end.
inline constexpr int kStopQuietMs = 100;
inline constexpr int kStopMarginMs = 1000;
// Streams one connection may have open at once (HTTP/2 SETTINGS_MAX_CONCURRENT_STREAMS); a client
// that wants more waits for one to end (gRPC queues them client-side). With BDP probing off (see
// Server::Start) a stream's receive window stays at gRPC's 64 KiB, so that a client that writes
// and never reads holds at most about that much of the server's memory per stream.
inline constexpr int kMaxConcurrentStreamsPerConnection = 256;

struct ServerFlags {
  std::string listen = "127.0.0.1:50051";         // HOST:PORT; port 0 picks a free port
  std::string metrics_listen = "127.0.0.1:9151";  // HOST:PORT, port 0 picks one; "none": off
  // A second gRPC port, always plaintext, that serves grpc.health.v1.Health alone (the same
  // statuses as the main port; no other service is registered on it, so a call to one is
  // UNIMPLEMENTED). For probes that present no client certificate (the kubelet's gRPC probe)
  // when the main port requires mutual TLS. "none": off. Port 0 picks a free port (printed).
  std::string health_listen = "none";
  // Worker threads; 0: the machine's cores. The sync pool keeps up to threads + 1 idle pollers
  // (a call runs on the thread that picked it up; more concurrent calls get more threads, up to
  // threads + 256 so that long-lived streams never exhaust it), and a service may bound its
  // concurrent CPU work by it (collisiond: at most `threads` checks compute at once).
  int threads = 0;
  double shutdown_grace_s = 5.0;  // time in-flight calls get after SIGTERM
  // gRPC's polling engine for the process, applied by rpc::ConfigureProcess (process.h): "poll",
  // "epoll1", or "" for gRPC's default. collisiond and the planner default to "poll", so that the
  // thread waiting on a stream's completion queue reads and answers its messages itself.
  std::string poll_strategy = "";
  // gRPC's memory quota for this server's transport buffers (MiB; at least twice the largest
  // message the server takes, so that one fits whatever else is held). Under pressure gRPC shrinks
  // the HTTP/2 windows it offers and stops reading from connections until memory is returned.
  int memory_quota_mib = 128;
  // Transport security (tls.h): --tls-cert, --tls-key, --tls-ca (mutual TLS: every client needs a
  // certificate from the CA), or --plaintext. Start refuses a server with neither
  // (INVALID_ARGUMENT naming the flags). A server that is also a client (the planner) uses the
  // same files for its own channels (ConfigureClientTransport).
  TlsFlags tls = {};
  // --authz-policy: the authorization policy file (authz.h), reloaded on change; "": every client
  // of --tls-ca may call every method but ServerOptions::guarded_methods. Needs TLS.
  std::string authz_policy = "";

  // Registers --listen, --metrics-listen, --threads, --shutdown-grace-s, --poll-strategy,
  // --memory-quota-mib, the TLS flags (TlsFlags::Register) and --authz-policy, with
  // the values above as the defaults shown by --help.
  void Register(cli::FlagSet* flags);
  // threads, or the number of cores when 0 (at least 1).
  int ResolvedThreads() const;
};

// The start of every server's main: parses `args` into `flags` (where server_flags is
// registered), applies the process-wide settings (ConfigureProcess with server_flags'
// poll strategy), checks the transport flags (TlsFlags::Validate for a server; --authz-policy
// only with TLS), makes the server's TLS files the process's client credentials too
// (ConfigureClientTransport: the planner's channels present the planner's certificate) and
// answers --help. Returns the exit code when the program ends here (0 after
// --help; 2 for bad usage, its message printed as "PROGRAM: MESSAGE"), else nullopt.
std::optional<int> ParseServerArgs(absl::string_view program, cli::FlagSet* flags,
                                   const ServerFlags& server_flags,
                                   const std::vector<std::string>& args);

struct ServiceEntry {
  grpc::Service* service = nullptr;  // not owned; outlives the server
  std::string full_name;             // "vrc.v1.CollisionService": health reports it SERVING
};

struct ServerOptions {
  std::string name;  // program name, first word of the printed lines ("collisiond")
  ServerFlags flags;
  std::vector<ServiceEntry> services;
  // Served by the exposer when metrics are on; null: an empty registry is made.
  std::shared_ptr<prometheus::Registry> registry;
  int max_message_bytes = kMaxMessageBytes;
  int max_connection_age_ms = kMaxConnectionAgeMs;
  int max_connection_age_grace_ms = kMaxConnectionAgeGraceMs;
  // Stop on SIGTERM/SIGINT (a self-pipe watcher thread). Off for servers embedded in tests. The
  // watcher thread unblocks both signals for itself, so a main that blocks them before starting
  // any thread (a signal during its start-up then waits for the server) still gets them.
  bool handle_signals = true;
  // Run once as the stop begins (after SIGTERM/SIGINT or Stop(); `signal` is the signal's
  // number, 0 for Stop()), in Wait, before health turns NOT_SERVING and gRPC stops taking calls;
  // the calls go on meanwhile. The machine box halts its arm here: the arm must be at rest before
  // the server drains its calls (a trajectory stream would keep it moving through the grace).
  std::function<void(int signal)> before_drain = nullptr;
  // Run on the signal thread for each SIGUSR1, while the server goes on serving (only with
  // handle_signals). The machine box halts its arm here: a way to stop it that needs no new
  // connection (`kill -USR1 PID`), for when the box accepts none (out of descriptors, its
  // listener refusing). Null: SIGUSR1 keeps its default action.
  std::function<void()> on_halt_signal = nullptr;
  // RunServer only: run once the stop is over, right before RunServer returns or ends the
  // process (`drained`: gRPC's drain finished; see RunServer), for what the main must still
  // close or flush. An error is RunServer's result (said on stderr, exit code 1, when RunServer
  // ends the process).
  std::function<absl::Status(bool drained)> after_stop = nullptr;
  // Print the "NAME listening on" / "NAME metrics on" lines to stdout.
  bool print_addresses = true;
  // Methods of `services` on gRPC's async API (not owned; they outlive the server). When there
  // are any, the server runs one completion queue and one thread per --threads for them (see
  // async_method.h); the sync methods keep the sync pool.
  std::vector<AsyncMethod*> async_methods = {};
  // Full method names ("/vrc.v1.MachineBoxService/Stop") that under TLS no client may call until
  // an --authz-policy names who may (authz.h): the machine box's commands that move the arm.
  std::vector<std::string> guarded_methods = {};
  // Full method names whose every call (and every refusal of one) is written to the audit log,
  // one JSON line each, and counted (audit.h); empty: no audit log.
  std::vector<std::string> audited_methods = {};
  std::string audit_log_path = "";  // the audit log's file (appended to); "": stderr
};

class Server {
 public:
  // Validates the flags (INVALID_ARGUMENT naming the flag; NOT_FOUND naming a TLS or policy file
  // that cannot be read), starts the exposer and the gRPC
  // server (UNAVAILABLE naming the address when it cannot bind), sets health SERVING for every
  // service and overall, prints the address lines.
  static absl::StatusOr<std::unique_ptr<Server>> Start(ServerOptions options);
  // Stops (as on SIGTERM) and waits if still running.
  ~Server();

  // "HOST:PORT" as bound (the real port when 0 was asked for).
  const std::string& address() const { return address_; }
  int port() const { return port_; }
  // The metrics port; 0 with --metrics-listen none.
  int metrics_port() const;
  // The health-only port (ServerFlags::health_listen); 0 with --health-listen none.
  int health_port() const;
  const std::shared_ptr<prometheus::Registry>& registry() const { return options_.registry; }

  // Calls in flight across every service of the server (sync and async methods, health and
  // reflection included). A call counts from its first interceptor hook (its metadata arrived and
  // a gRPC thread took it up) until its grpc::ServerContext is destroyed: for a sync method after
  // its handler returned and its status went out, for an async method when the method deletes
  // the call's state (which must happen before the server is destroyed). An open stream counts,
  // idle or not; an idle client connection does not. Thread-safe.
  int64_t calls_in_flight() const;

  // Begins the graceful stop (thread-safe, idempotent; what SIGTERM does).
  void Stop();
  // Blocks until Stop() (or a signal), then stops the server: health NOT_SERVING (Watch streams
  // end), then gRPC's Shutdown(now + --shutdown-grace-s) on a drain thread of the server's own:
  // no new call is accepted, calls in flight run on and those still running at the deadline are
  // cancelled. gRPC's drain also waits for every client connection to close, which a client
  // holding an idle channel open does not do before the deadline; so Wait returns as soon as
  //   - gRPC's drain finished (drained() is true; the async queues are shut down, their threads
  //     joined), or
  //   - no call has been in flight, and none started, for kStopQuietMs since gRPC's shutdown
  //     began (drained() may still be false: only idle connections are left),
  // and at the latest kStopMarginMs after the grace deadline (calls_in_flight() > 0 then: handlers
  // that did not end on their cancellation). Returns OK.
  // When it returned before drained(), gRPC's drain thread still runs (until the last connection
  // closes or the grace deadline): ~Server joins it, so destroying the server may block until
  // then; a main with nothing left to do leaves with std::_Exit instead, as RunServer does.
  // Thread-safe; calls after the first return at once (OK).
  absl::Status Wait();
  // True once gRPC's drain finished (every call and client connection ended). Thread-safe.
  bool drained() const;

 private:
  friend absl::Status RunServer(ServerOptions options);
  struct Impl;
  explicit Server(ServerOptions options);

  ServerOptions options_;
  std::string address_;
  int port_ = 0;
  std::unique_ptr<Impl> impl_;
  std::unique_ptr<grpc::Server> server_;
};

// Start() then Wait(): what a server's main calls, right before it returns. OK after a
// signal-initiated stop. The metrics exposer is left to the process exit (it serves scrapes to
// the end), so SIGTERM ends the process as soon as the gRPC calls drained.
// When gRPC's drain has not finished as Wait returns (idle client connections left, or calls
// that ignored their cancellation, said on stderr), it flushes stdio and ends the process with
// std::_Exit(0) (no destructor races gRPC's drain thread; std::_Exit(1) when options.after_stop
// failed): the main's code after RunServer then does not run.
absl::Status RunServer(ServerOptions options);

}  // namespace vrc::rpc
