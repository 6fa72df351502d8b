#include "internal/rpc/server.h"
#include "internal/rpc/process.h"

#include <arpa/inet.h>
#include <grpc/grpc.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "gmock/gmock.h"
#include "internal/common/mutex.h"
#include "vrc/v1/collision.grpc.pb.h"

namespace vrc::rpc {
namespace {

// As every main does before its first gRPC object (process.h): above all, absl::Mutex deadlock
// detection off, whose lock graph in Debian's uninstrumented Abseil TSan reports as a race.
class ProcessEnvironment : public ::testing::Environment {
 public:
  void SetUp() override { ASSERT_TRUE(ConfigureProcess("").ok()); }
};
const auto* const kProcessEnvironment = ::testing::AddGlobalTestEnvironment(new ProcessEnvironment);

using ::testing::HasSubstr;

// GetModelInfo on the async API, answered with the queue's index as the robot name, so that a
// test sees which queue (so which thread) served the call.
class AsyncModelInfo final
    : public v1::CollisionService::WithAsyncMethod_GetModelInfo<v1::CollisionService::Service>,
      public AsyncMethod {
 public:
  void Listen(grpc::ServerCompletionQueue* cq) override {
    ++listens_;
    new Call(this, cq);
  }
  int listens() const { return listens_; }
  int live_calls() const { return live_; }
  int answered() const { return answered_; }

 private:
  class Call final : public AsyncTag {
   public:
    Call(AsyncModelInfo* service, grpc::ServerCompletionQueue* cq)
        : service_(service), cq_(cq), responder_(&context_) {
      ++service_->live_;
      service_->RequestGetModelInfo(&context_, &request_, &responder_, cq_, cq_, this);
    }
    void Proceed(bool ok) override {
      if (!ok || answered_) {  // a request the shutdown ended, or the answer went out
        --service_->live_;
        delete this;
        return;
      }
      new Call(service_, cq_);
      v1::ModelInfo info;
      info.set_robot_name("served asynchronously");
      answered_ = true;
      ++service_->answered_;
      responder_.Finish(info, grpc::Status::OK, this);
    }

   private:
    AsyncModelInfo* service_;
    grpc::ServerCompletionQueue* cq_;
    grpc::ServerContext context_;
    v1::GetModelInfoRequest request_;
    grpc::ServerAsyncResponseWriter<v1::ModelInfo> responder_;
    bool answered_ = false;
  };

  std::atomic<int> listens_{0};
  std::atomic<int> live_{0};
  std::atomic<int> answered_{0};
};

// CheckAngles (sync) and GetModelInfo (async) held open until Release(): calls in flight that a
// test ends when it wants. CheckAngles ignores cancellation, as a stuck handler would.
class HeldCalls final
    : public v1::CollisionService::WithAsyncMethod_GetModelInfo<v1::CollisionService::Service>,
      public AsyncMethod {
 public:
  void Listen(grpc::ServerCompletionQueue* cq) override { new Call(this, cq); }

  grpc::Status CheckAngles(grpc::ServerContext*, const v1::CheckAnglesRequest*,
                           v1::CheckResponse* response) override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    ++sync_entered_;
    cv_.NotifyAll();
    while (!released_) cv_.Wait(&mu_);
    response->set_free(true);
    return grpc::Status::OK;
  }

  // Answers every held call and every later one at once.
  void Release() ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    released_ = true;
    for (Call* call : held_) call->Answer();
    held_.clear();
    cv_.NotifyAll();
  }
  // Until `sync` CheckAngles and `async` GetModelInfo calls arrived (at most 20 s).
  bool WaitEntered(int sync, int async) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (sync_entered_ < sync || async_entered_ < async) {
      if (!cv_.WaitUntil(&mu_, until)) return sync_entered_ >= sync && async_entered_ >= async;
    }
    return true;
  }

 private:
  class Call final : public AsyncTag {
   public:
    Call(HeldCalls* service, grpc::ServerCompletionQueue* cq)
        : service_(service), cq_(cq), responder_(&context_) {
      service_->RequestGetModelInfo(&context_, &request_, &responder_, cq_, cq_, this);
    }
    void Proceed(bool ok) override {
      bool answered;
      {
        // Answer may have run on another thread (Release); the completion queue orders it before
        // this, but through libgrpc, which ThreadSanitizer cannot see into.
        MutexLock lock(&service_->mu_);
        answered = answered_;
      }
      if (!ok || answered) {  // a request the shutdown ended, or the answer went out
        delete this;
        return;
      }
      new Call(service_, cq_);
      MutexLock lock(&service_->mu_);
      ++service_->async_entered_;
      service_->cv_.NotifyAll();
      if (service_->released_) {
        Answer();
      } else {
        service_->held_.push_back(this);
      }
    }
    // Under the service's mu_ (so not while Proceed runs for the call's arrival).
    void Answer() {
      answered_ = true;
      responder_.Finish(v1::ModelInfo(), grpc::Status::OK, this);
    }

   private:
    HeldCalls* service_;
    grpc::ServerCompletionQueue* cq_;
    grpc::ServerContext context_;
    v1::GetModelInfoRequest request_;
    grpc::ServerAsyncResponseWriter<v1::ModelInfo> responder_;
    bool answered_ = false;
  };

  Mutex mu_;
  CondVar cv_;
  bool released_ ABSL_GUARDED_BY(mu_) = false;
  int sync_entered_ ABSL_GUARDED_BY(mu_) = 0;
  int async_entered_ ABSL_GUARDED_BY(mu_) = 0;
  std::vector<Call*> held_ ABSL_GUARDED_BY(mu_);
};

// Polls `done` for at most 20 s (not a timing assert: a generous bound on something that happens
// within milliseconds).
template <typename F>
bool Eventually(F done) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!done()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

std::unique_ptr<grpc::ClientContext> Context() {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  return context;
}

ServerOptions TestOptions() {
  ServerOptions options;
  options.name = "test";
  options.flags.listen = "127.0.0.1:0";
  options.flags.metrics_listen = "none";
  options.flags.threads = 2;
  options.flags.shutdown_grace_s = 1;
  options.flags.tls.plaintext = true;
  options.handle_signals = false;
  options.print_addresses = false;
  return options;
}

// A server of `service` (a CollisionService and an AsyncMethod): its sync methods on the sync
// pool, its async ones on the server's queues when `with_async`. Null (and a test failure) when
// it does not start.
template <typename Service>
std::unique_ptr<Server> StartServer(Service* service, double grace_s, bool with_async) {
  ServerOptions options = TestOptions();
  options.flags.shutdown_grace_s = grace_s;
  options.services.push_back({service, v1::CollisionService::service_full_name()});
  if (with_async) options.async_methods.push_back(service);
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(options);
  EXPECT_TRUE(server.ok()) << server.status();
  return server.ok() ? *std::move(server) : nullptr;
}

std::unique_ptr<v1::CollisionService::Stub> StubOf(const Server& server) {
  return v1::CollisionService::NewStub(
      grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
}

TEST(ServerTest, AsyncMethodIsServedOnOneQueuePerThreadAndItsRequestsEndAtShutdown) {
  AsyncModelInfo service;
  std::unique_ptr<Server> server = StartServer(&service, /*grace_s=*/1, /*with_async=*/true);
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(service.listens(), 2);  // one queue per --threads

  auto stub = StubOf(*server);
  for (int i = 0; i < 5; ++i) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    v1::ModelInfo info;
    const grpc::Status s = stub->GetModelInfo(&context, {}, &info);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(info.robot_name(), "served asynchronously");
  }
  EXPECT_EQ(service.answered(), 5);
  // One pending request per queue; the answered calls are gone (each once its Finish completed,
  // which may be just after the client got the answer).
  EXPECT_TRUE(Eventually([&] { return service.live_calls() == 2; })) << service.live_calls();

  server->Stop();
  ASSERT_TRUE(server->Wait().ok());
  EXPECT_EQ(service.live_calls(), 0) << "a pending request outlived the server's queues";
}

TEST(ServerTest, TheServicesOtherMethodsStayOnTheSyncPool) {
  // CheckAngles is not overridden: the sync pool answers it UNIMPLEMENTED while GetModelInfo is
  // on the async API. Both on one server.
  AsyncModelInfo service;
  std::unique_ptr<Server> server = StartServer(&service, /*grace_s=*/1, /*with_async=*/true);
  ASSERT_NE(server, nullptr);
  auto stub = StubOf(*server);
  grpc::ClientContext context;
  v1::CheckResponse response;
  EXPECT_EQ(stub->CheckAngles(&context, {}, &response).error_code(),
            grpc::StatusCode::UNIMPLEMENTED);
}

TEST(ServerTest, CallsInFlightCountsSyncAndAsyncCallsUntilTheyEnd) {
  HeldCalls service;
  std::unique_ptr<Server> server = StartServer(&service, /*grace_s=*/1, /*with_async=*/true);
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(server->calls_in_flight(), 0);

  auto stub = StubOf(*server);
  grpc::Status sync_status, async_status;
  std::thread sync_call([&] {
    v1::CheckResponse response;
    sync_status = stub->CheckAngles(Context().get(), {}, &response);
  });
  std::thread async_call([&] {
    v1::ModelInfo info;
    async_status = stub->GetModelInfo(Context().get(), {}, &info);
  });
  ASSERT_TRUE(service.WaitEntered(1, 1));
  EXPECT_EQ(server->calls_in_flight(), 2);  // one sync, one async: both held

  service.Release();
  sync_call.join();
  async_call.join();
  EXPECT_TRUE(sync_status.ok()) << sync_status.error_message();
  EXPECT_TRUE(async_status.ok()) << async_status.error_message();
  // A call stops counting when its ServerContext goes, just after its status went out.
  EXPECT_TRUE(Eventually([&] { return server->calls_in_flight() == 0; }))
      << server->calls_in_flight() << " call(s) still counted";
}

// A client connection that speaks just enough HTTP/2 for the server to take it as a channel (the
// client preface and an empty SETTINGS frame; it reads the server's first frame, so the server's
// transport is up), then stays open and reads nothing: an idle channel whose client does not
// answer the server's GOAWAY. (A gRPC client in another process reads the GOAWAY only when it
// next polls that connection: its backup poller, every 5 s. An in-process gRPC client is polled
// by the server's own threads under epoll1, so it would close at once and prove nothing.)
class IdleConnection {
 public:
  explicit IdleConnection(int port) {
    fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) return;
    static constexpr char kPrefaceAndSettings[] =
        "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"  // 24 bytes
        "\0\0\0\x04\0\0\0\0\0";             // SETTINGS, length 0, stream 0
    const size_t length = sizeof(kPrefaceAndSettings) - 1;
    if (write(fd_, kPrefaceAndSettings, length) != static_cast<ssize_t>(length)) return;
    char header[9];  // the server's SETTINGS frame header
    size_t got = 0;
    while (got < sizeof(header)) {
      const ssize_t n = read(fd_, header + got, sizeof(header) - got);
      if (n <= 0) return;
      got += static_cast<size_t>(n);
    }
    up_ = header[3] == 0x04;
  }
  ~IdleConnection() { Close(); }
  bool up() const { return up_; }
  void Close() {
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
  bool up_ = false;
};

// The stop waits for the calls in flight, not for an idle client connection: with a 30 s grace,
// Wait returns once no call is left, while gRPC's own drain still waits for the open connection
// (drained() false); that drain finishes when the client closes it.
TEST(ServerTest, WaitEndsWithTheCallsWhileAnIdleConnectionStaysOpen) {
  HeldCalls service;
  service.Release();  // answered at once
  std::unique_ptr<Server> server = StartServer(&service, /*grace_s=*/30, /*with_async=*/true);
  ASSERT_NE(server, nullptr);
  {
    auto stub = StubOf(*server);
    v1::CheckResponse response;
    const grpc::Status sync = stub->CheckAngles(Context().get(), {}, &response);
    ASSERT_TRUE(sync.ok()) << sync.error_message();
    v1::ModelInfo info;
    const grpc::Status async = stub->GetModelInfo(Context().get(), {}, &info);
    ASSERT_TRUE(async.ok()) << async.error_message();
  }
  IdleConnection idle(server->port());
  ASSERT_TRUE(idle.up()) << "no HTTP/2 connection to " << server->address();

  server->Stop();
  ASSERT_TRUE(server->Wait().ok());
  EXPECT_EQ(server->calls_in_flight(), 0);
  EXPECT_FALSE(server->drained()) << "gRPC's drain ended: the idle connection did not hold it";
  EXPECT_TRUE(server->Wait().ok());  // a second Wait returns at once

  idle.Close();
  EXPECT_TRUE(Eventually([&] { return server->drained(); }))
      << "gRPC's drain did not end when the idle connection closed";
}

// A call in flight keeps Wait waiting; it is answered (not cancelled) and Wait returns after it.
TEST(ServerTest, WaitWaitsForTheCallInFlight) {
  HeldCalls service;
  std::unique_ptr<Server> server = StartServer(&service, /*grace_s=*/30, /*with_async=*/false);
  ASSERT_NE(server, nullptr);
  auto stub = StubOf(*server);
  grpc::Status held_status;
  v1::CheckResponse response;
  std::thread held([&] { held_status = stub->CheckAngles(Context().get(), {}, &response); });
  ASSERT_TRUE(service.WaitEntered(1, 0));

  server->Stop();
  std::atomic<bool> waited{false};
  std::thread waiter([&] {
    EXPECT_TRUE(server->Wait().ok());
    waited = true;
  });
  // Well past the quiet time: Wait must still be waiting for the held call.
  std::this_thread::sleep_for(std::chrono::milliseconds(5 * kStopQuietMs));
  EXPECT_FALSE(waited.load()) << "Wait returned while a call was in flight";
  EXPECT_EQ(server->calls_in_flight(), 1);

  service.Release();
  held.join();
  waiter.join();
  EXPECT_TRUE(held_status.ok()) << held_status.error_message();
  EXPECT_TRUE(response.free()) << "not the handler's answer";
  EXPECT_EQ(server->calls_in_flight(), 0);
}

// A handler that ignores its cancellation: Wait gives up kStopMarginMs after the grace deadline
// and says so through calls_in_flight(); the server's destruction then waits for the handler.
TEST(ServerTest, WaitGivesUpOnAHandlerThatOutlivesTheGracePeriod) {
  HeldCalls service;
  std::unique_ptr<Server> server = StartServer(&service, /*grace_s=*/0.2, /*with_async=*/false);
  ASSERT_NE(server, nullptr);
  auto stub = StubOf(*server);
  grpc::Status held_status;
  std::thread held([&] {
    v1::CheckResponse response;
    held_status = stub->CheckAngles(Context().get(), {}, &response);
  });
  ASSERT_TRUE(service.WaitEntered(1, 0));

  server->Stop();
  ASSERT_TRUE(server->Wait().ok());
  EXPECT_EQ(server->calls_in_flight(), 1) << "the stuck handler is still counted";
  EXPECT_FALSE(server->drained());
  held.join();  // gRPC cancelled the call at the grace deadline: the client is told
  EXPECT_EQ(held_status.error_code(), grpc::StatusCode::UNAVAILABLE) << held_status.error_message();
  EXPECT_THAT(held_status.error_message(), HasSubstr("Cancelling all calls"));

  service.Release();  // the handler returns; the destruction joins gRPC's drain
  server.reset();
}

// before_drain runs once as the stop begins, while the server still answers calls, and before
// health turns NOT_SERVING.
TEST(ServerTest, BeforeDrainRunsOnceAtTheStopWhileCallsAreStillServed) {
  HeldCalls service;
  service.Release();
  ServerOptions options = TestOptions();
  options.services.push_back({&service, v1::CollisionService::service_full_name()});
  options.async_methods.push_back(&service);
  std::atomic<int> runs{0};
  int signal_seen = -1;
  bool call_ok = false;
  std::string address;
  options.before_drain = [&](int signal_number) {
    ++runs;
    signal_seen = signal_number;
    auto stub = v1::CollisionService::NewStub(
        grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
    v1::CheckResponse response;
    call_ok = stub->CheckAngles(Context().get(), {}, &response).ok();
  };
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(options);
  ASSERT_TRUE(server.ok()) << server.status();
  address = (*server)->address();
  (*server)->Stop();
  (*server)->Stop();
  ASSERT_TRUE((*server)->Wait().ok());
  ASSERT_TRUE((*server)->Wait().ok());
  EXPECT_EQ(runs.load(), 1);
  EXPECT_EQ(signal_seen, 0);  // Stop(), not a signal
  EXPECT_TRUE(call_ok) << "the server no longer answered in before_drain";
}

// Waits until SIGTERM has a handler other than the default (a Server's, once it started).
bool SigtermHandled() {
  return Eventually([] {
    struct sigaction current {};
    sigaction(SIGTERM, nullptr, &current);
    return current.sa_handler != SIG_DFL;
  });
}

// RunServer with its signal handling: SIGTERM reaches before_drain with its number, then
// after_stop runs and its error is RunServer's result. (With no connection ever made, gRPC's
// drain ends at once; were it still running, RunServer would end this process with code 1.)
TEST(RunServerTest, ASignalRunsBeforeDrainThenAfterStopWhoseErrorIsTheResult) {
  ServerOptions options = TestOptions();
  options.handle_signals = true;
  int signal_seen = -1;
  bool after_ran = false, drained_seen = false;
  options.before_drain = [&](int signal_number) { signal_seen = signal_number; };
  options.after_stop = [&](bool drained) {
    after_ran = true;
    drained_seen = drained;
    return absl::DataLossError("log file: disk full");
  };
  std::thread signaller([] {
    if (SigtermHandled()) kill(getpid(), SIGTERM);
  });
  const absl::Status s = RunServer(options);
  signaller.join();
  EXPECT_EQ(signal_seen, SIGTERM);
  EXPECT_TRUE(after_ran);
  EXPECT_TRUE(drained_seen);
  EXPECT_EQ(s.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(s.message(), "log file: disk full");
  struct sigaction current {};
  sigaction(SIGTERM, nullptr, &current);
  EXPECT_EQ(current.sa_handler, SIG_DFL) << "the server's handler outlived it";
}

TEST(ServerTest, PollStrategyIsCheckedByName) {
  const absl::Status s = ConfigureProcess("epoll");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "--poll-strategy must be poll, epoll1 or empty, got 'epoll'");
  EXPECT_TRUE(ConfigureProcess("").ok());  // gRPC's default: nothing to set
}

TEST(ServerTest, MemoryQuotaMustHoldTwiceTheLargestMessage) {
  ServerOptions options = TestOptions();
  options.max_message_bytes = 8 << 20;
  options.flags.memory_quota_mib = 15;
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(options);
  ASSERT_FALSE(server.ok());
  EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(server.status().message(),
            "--memory-quota-mib must be in [16, 1048576] (at least twice the largest message, "
            "8388608 bytes), got 15");
  options.flags.memory_quota_mib = 16;
  server = Server::Start(options);
  EXPECT_TRUE(server.ok()) << server.status();
}

TEST(ServerTest, StartRefusesAServerWithoutTransportSecurityChosen) {
  ServerOptions options = TestOptions();
  options.flags.tls.plaintext = false;
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(options);
  ASSERT_FALSE(server.ok());
  EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(server.status().message(), HasSubstr("--tls-cert, --tls-key and --tls-ca"));
  EXPECT_THAT(server.status().message(), HasSubstr("--plaintext"));
  options.flags.tls.cert = "/nonexistent/cert.pem";
  server = Server::Start(options);
  ASSERT_FALSE(server.ok());
  EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(server.status().message(), HasSubstr("missing: --tls-key --tls-ca"));
  options.flags.tls.key = "/nonexistent/key.pem";
  options.flags.tls.ca = "/nonexistent/ca.pem";
  server = Server::Start(options);
  ASSERT_FALSE(server.ok());
  EXPECT_EQ(server.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(server.status().message(),
              HasSubstr("--tls-cert: cannot read '/nonexistent/cert.pem'"));
}

TEST(ServerTest, PollStrategyAfterGrpcStartedIsFailedPrecondition) {
  grpc_init();
  const absl::Status s = ConfigureProcess("poll");
  grpc_shutdown();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("gRPC is already initialized"));
}

}  // namespace
}  // namespace vrc::rpc

namespace vrc::rpc {
namespace {

TEST(ParseServerArgsTest, EndsTheProgramOnHelpAndOnBadUsageOnly) {
  auto parse = [](const std::vector<std::string>& args) {
    cli::FlagSet flags("test");
    ServerFlags server_flags;
    server_flags.Register(&flags);
    return ParseServerArgs("test", &flags, server_flags, args);
  };
  EXPECT_EQ(parse({"--listen", "127.0.0.1:0", "--plaintext"}), std::nullopt);
  // Plaintext only by the explicit flag: neither TLS files nor --plaintext is bad usage.
  EXPECT_EQ(parse({"--listen", "127.0.0.1:0"}), 2);
  EXPECT_EQ(parse({"--plaintext", "--authz-policy", "policy.yaml"}), 2);
  EXPECT_EQ(parse({"--plaintext", "--tls-ca", "ca.pem"}), 2);
  EXPECT_EQ(parse({"--help"}), 0);
  EXPECT_EQ(parse({"--no-such-flag"}), 2);
  EXPECT_EQ(parse({"positional"}), 2);
  EXPECT_EQ(parse({"--poll-strategy", "epoll"}), 2);
}

}  // namespace
}  // namespace vrc::rpc
