#include "internal/rpc/server.h"

#include <grpc/grpc.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>

#include "gmock/gmock.h"
#include "vrc/v1/collision.grpc.pb.h"

namespace vrc::rpc {
namespace {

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

ServerOptions TestOptions() {
  ServerOptions options;
  options.name = "test";
  options.flags.listen = "127.0.0.1:0";
  options.flags.metrics_listen = "none";
  options.flags.threads = 2;
  options.flags.shutdown_grace_s = 1;
  options.handle_signals = false;
  options.print_addresses = false;
  return options;
}

TEST(ServerTest, AsyncMethodIsServedOnOneQueuePerThreadAndItsRequestsEndAtShutdown) {
  AsyncModelInfo service;
  ServerOptions options = TestOptions();
  options.services.push_back({&service, v1::CollisionService::service_full_name()});
  options.async_methods.push_back(&service);
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(options);
  ASSERT_TRUE(server.ok()) << server.status();
  EXPECT_EQ(service.listens(), 2);  // one queue per --threads

  auto stub = v1::CollisionService::NewStub(
      grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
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
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (service.live_calls() != 2 && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  EXPECT_EQ(service.live_calls(), 2);

  (*server)->Stop();
  ASSERT_TRUE((*server)->Wait().ok());
  EXPECT_EQ(service.live_calls(), 0) << "a pending request outlived the server's queues";
}

TEST(ServerTest, TheServicesOtherMethodsStayOnTheSyncPool) {
  // CheckAngles is not overridden: the sync pool answers it UNIMPLEMENTED while GetModelInfo is
  // on the async API. Both on one server.
  AsyncModelInfo service;
  ServerOptions options = TestOptions();
  options.services.push_back({&service, v1::CollisionService::service_full_name()});
  options.async_methods.push_back(&service);
  absl::StatusOr<std::unique_ptr<Server>> server = Server::Start(options);
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = v1::CollisionService::NewStub(
      grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  v1::CheckResponse response;
  EXPECT_EQ(stub->CheckAngles(&context, {}, &response).error_code(),
            grpc::StatusCode::UNIMPLEMENTED);
}

TEST(ServerTest, PollStrategyIsCheckedByName) {
  ServerFlags flags;
  flags.poll_strategy = "epoll";
  const absl::Status s = flags.ApplyPollStrategy();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "--poll-strategy must be poll, epoll1 or empty, got 'epoll'");
  flags.poll_strategy = "";
  EXPECT_TRUE(flags.ApplyPollStrategy().ok());  // gRPC's default: nothing to set
}

TEST(ServerTest, PollStrategyAfterGrpcStartedIsFailedPrecondition) {
  grpc_init();
  ServerFlags flags;
  flags.poll_strategy = "poll";
  const absl::Status s = flags.ApplyPollStrategy();
  grpc_shutdown();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("gRPC is already initialized"));
}

}  // namespace
}  // namespace vrc::rpc
