// Availability under abuse (issue 16), on the real binaries on loopback: a server that runs out
// of file descriptors keeps accepting once they are free, refuses new connections cleanly near
// its limit, and counts the refusals.
#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "google/protobuf/stubs/logging.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "internal/metrics/http_get.h"
#include "internal/metrics/prometheus_text.h"
#include "internal/scene/scene.h"
#include "internal/testing/service_process.h"
#include "vrc/v1/collision.grpc.pb.h"
#include "vrc/v1/machinebox.grpc.pb.h"

namespace vrc {
namespace {

using Clock = std::chrono::steady_clock;

// The file-descriptor limit the servers run under here (soft and hard, as `ulimit -n` sets both):
// small, so that the test stays quick; the image's containers run with 1024.
constexpr int kDescriptorLimit = 256;

std::unique_ptr<testing::ServiceProcess> StartUnderLimit(const std::string& program,
                                                         std::vector<std::string> args) {
  args.insert(args.begin(), {absl::StrCat("--nofile=", kDescriptorLimit, ":", kDescriptorLimit),
                             std::string(VRC_BINARY_DIR) + "/bin/" + program});
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> server =
      testing::ServiceProcess::Start("/usr/bin/prlimit", std::move(args));
  if (!server.ok()) {
    ADD_FAILURE() << server.status();
    return nullptr;
  }
  return *std::move(server);
}

int Port(const std::string& address) {
  int port = 0;
  EXPECT_TRUE(absl::SimpleAtoi(address.substr(address.rfind(':') + 1), &port)) << address;
  return port;
}

// A channel of its own to `address`: a new connection, not one shared with other channels.
std::shared_ptr<grpc::Channel> NewChannel(const std::string& address) {
  grpc::ChannelArguments args;
  args.SetInt("grpc.use_local_subchannel_pool", 1);
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
}

// The overall health check on `channel` within timeout_s.
grpc::Status CheckHealth(const std::shared_ptr<grpc::Channel>& channel, double timeout_s) {
  auto stub = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::milliseconds(static_cast<int>(timeout_s * 1000)));
  grpc::health::v1::HealthCheckRequest request;
  grpc::health::v1::HealthCheckResponse response;
  return stub->Check(&context, request, &response);
}

double Refused(const std::string& metrics_address, const std::string& reason) {
  absl::StatusOr<std::string> page = metrics::HttpGet(metrics_address, "/metrics", 2.0);
  if (!page.ok()) return -1;
  absl::StatusOr<double> value = metrics::ParseSample(
      *page, absl::StrCat("vrc_server_connections_refused_total{reason=\"", reason, "\"}"));
  return value.ok() ? *value : -1;
}

// More connections than the pod has descriptors for: gRPC 1.51's listener stopped for good after
// its first EMFILE. With the accept guard the connections past the headroom are closed at once,
// the channel that was open keeps working, the metrics page answers, and once the flood is gone
// a new client connects.
TEST(AbuseTest, CollisiondKeepsAcceptingThroughADescriptorFlood) {
  auto pod = StartUnderLimit("collisiond", {"--plaintext", "--listen", "127.0.0.1:0",
                                            "--metrics-listen", "127.0.0.1:0", "--threads", "1"});
  ASSERT_NE(pod, nullptr);
  ASSERT_TRUE(CheckHealth(NewChannel(pod->address()), 5).ok());
  const std::shared_ptr<grpc::Channel> kept = NewChannel(pod->address());
  ASSERT_TRUE(CheckHealth(kept, 5).ok());

  std::vector<int> flood;
  for (int i = 0; i < kDescriptorLimit + 100; ++i) {
    // It sends nothing: gRPC keeps it, waiting for the HTTP/2 preface, for its 120 s handshake
    // timeout.
    const int fd = process::ConnectLoopback(Port(pod->address()));
    ASSERT_GE(fd, 0) << "connection " << i;
    flood.push_back(fd);
  }
  // The pod accepts what it can; the rest are closed as they come.
  const auto until = Clock::now() + std::chrono::seconds(10);
  while (Clock::now() < until && Refused(pod->metrics_address(), "descriptor_headroom") < 1) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_GE(Refused(pod->metrics_address(), "descriptor_headroom"), 1);
  const grpc::Status kept_status = CheckHealth(kept, 5);
  EXPECT_TRUE(kept_status.ok()) << "the open channel: " << kept_status.error_message();

  for (int fd : flood) close(fd);
  // The closes reach the pod within a moment; then a new client is served.
  grpc::Status fresh = grpc::Status(grpc::StatusCode::UNKNOWN, "not tried");
  const auto retry_until = Clock::now() + std::chrono::seconds(10);
  while (Clock::now() < retry_until && !(fresh = CheckHealth(NewChannel(pod->address()), 1)).ok()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(fresh.ok()) << "a new channel after the flood: " << fresh.error_message();
}

// Requests whose string field is not UTF-8 fail to parse, and protobuf logs each (about 220 bytes
// a request): a client could fill the pod's log. The pod writes such lines once a second at most.
TEST(AbuseTest, RequestsThatDoNotParseDoNotFloodTheLog) {
  const std::string log_path = ::testing::TempDir() + "/abuse_utf8_collisiond.log";
  std::remove(log_path.c_str());
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod = testing::ServiceProcess::Start(
      "/bin/sh", {"-c", absl::StrCat("exec ", VRC_BINARY_DIR,
                                     "/bin/collisiond --plaintext --listen "
                                     "127.0.0.1:0 --metrics-listen 127.0.0.1:0 --threads 1 2>",
                                     log_path)});
  ASSERT_TRUE(pod.ok()) << pod.status();
  // This process's own protobuf warns as it serializes such a string: not what is measured here.
  google::protobuf::SetLogHandler(nullptr);
  auto stub = v1::CollisionService::NewStub(
      grpc::CreateChannel((*pod)->address(), grpc::InsecureChannelCredentials()));
  v1::CheckAnglesRequest request;
  request.mutable_context()->set_scene_hash("\xff\xfe not UTF-8");
  constexpr int kRequests = 200;
  for (int i = 0; i < kRequests; ++i) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    v1::CheckResponse response;
    const grpc::Status s = stub->CheckAngles(&context, request, &response);
    ASSERT_FALSE(s.ok());
    ASSERT_NE(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
  }
  const auto started = Clock::now();
  (*pod)->Signal(SIGTERM);
  ASSERT_TRUE((*pod)->Wait(15).ok());
  const double seconds = std::chrono::duration<double>(Clock::now() - started).count();
  const std::string log = testing::ReadFile(log_path);
  int lines = 0;
  for (size_t at = 0; (at = log.find("UTF-8", at)) != std::string::npos; ++at) ++lines;
  EXPECT_GE(lines, 1) << "the first one is written";
  EXPECT_LE(lines, 5) << "of " << kRequests << " requests (" << seconds << " s to stop)\n"
                      << log.substr(0, 2000);
}

// Clients that open CheckStreams, send 256-configuration batches and never read the answers:
// the pod's memory for them is bounded, its health is answered within a second, and a client that
// does read gets its check answered meanwhile.
TEST(AbuseTest, StreamsThatNeverReadAreBoundedAndHealthAnswers) {
  auto pod = StartUnderLimit("collisiond", {"--plaintext", "--listen", "127.0.0.1:0",
                                            "--metrics-listen", "127.0.0.1:0", "--threads", "1"});
  ASSERT_NE(pod, nullptr);
  auto info_stub = v1::CollisionService::NewStub(
      grpc::CreateChannel(pod->address(), grpc::InsecureChannelCredentials()));
  v1::ModelInfo info;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(info_stub->GetModelInfo(&context, {}, &info).ok());
  }
  v1::StreamCheckRequest message;
  v1::CheckBatchRequest* batch = message.mutable_batch();
  batch->mutable_context()->set_model_hash(info.model_hash());
  batch->mutable_context()->set_scene_hash(scene::SceneHash(scene::Scene{}));
  batch->set_mode(v1::CheckBatchRequest::MODE_ALL);
  const int n = info.joints_size();
  batch->set_num_joints(n);
  for (int i = 0; i < 256 * n; ++i) batch->add_positions(0.0);

  const long rss_before = testing::ProcStatusKb(pod->pid(), "VmRSS");
  constexpr int kChannels = 30, kStreamsPerChannel = 10;
  std::vector<std::unique_ptr<grpc::ClientContext>> contexts;
  std::vector<std::thread> writers;
  std::atomic<bool> stop{false};
  std::atomic<int64_t> written{0};
  for (int c = 0; c < kChannels; ++c) {
    const std::shared_ptr<grpc::Channel> channel = NewChannel(pod->address());
    for (int k = 0; k < kStreamsPerChannel; ++k) {
      contexts.push_back(std::make_unique<grpc::ClientContext>());
      grpc::ClientContext* context = contexts.back().get();
      writers.emplace_back([channel, context, &message, &stop, &written] {
        auto stub = v1::CollisionService::NewStub(channel);
        auto stream = stub->CheckStream(context);
        while (!stop.load() && stream->Write(message)) written.fetch_add(1);
      });
    }
  }
  std::this_thread::sleep_for(std::chrono::seconds(4));
  const long rss_during = testing::ProcStatusKb(pod->pid(), "VmRSS");
  const auto health_start = Clock::now();
  const grpc::Status health = CheckHealth(NewChannel(pod->address()), 5);
  const double health_s = std::chrono::duration<double>(Clock::now() - health_start).count();
  v1::CheckAnglesRequest check;
  *check.mutable_context() = batch->context();
  check.mutable_positions()->Resize(n, 0.0);
  v1::CheckResponse verdict;
  grpc::Status checked;
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(2));
    checked = v1::CollisionService::NewStub(NewChannel(pod->address()))
                  ->CheckAngles(&context, check, &verdict);
  }
  stop.store(true);
  for (auto& context : contexts) context->TryCancel();
  for (std::thread& t : writers) t.join();
  std::printf(
      "%d non-reading streams: %lld messages of %zu bytes written; pod RSS %ld -> %ld kB; "
      "health %.3f s\n",
      kChannels * kStreamsPerChannel, static_cast<long long>(written.load()),
      message.ByteSizeLong(), rss_before, rss_during, health_s);
  EXPECT_TRUE(health.ok()) << health.error_message();
  EXPECT_LT(health_s, 1.0);
  EXPECT_TRUE(checked.ok()) << checked.error_message();
  // 300 such streams cost the pod at most 64 MB (the README's "Under abuse" table has what they
  // cost).
  EXPECT_LT(rss_during - rss_before, 64 * 1024) << "kB";
}

// A trajectory that holds every joint at 0 for duration_s, sampled every 25 ms: valid for a box
// at rest at 0, and as large as its duration makes it (about 160 bytes a point for 6 joints).
v1::Trajectory Hold(const v1::MachineBoxState& state, double duration_s) {
  v1::Trajectory t;
  for (const std::string& name : state.joint_names()) t.add_joint_names(name);
  t.set_cycle_s(0.025);
  const int n = state.joint_names_size();
  const int points = static_cast<int>(duration_s / 0.025) + 1;
  for (int k = 0; k < points; ++k) {
    v1::TrajectoryPoint* p = t.add_points();
    p->set_time_from_start_s(k * 0.025);
    for (int j = 0; j < n; ++j) {
      p->add_positions(0.0);
      p->add_velocities(0.0);
      p->add_accelerations(0.0);
    }
  }
  return t;
}

// A request's control is judged before its body is read (issue 16, defect 4): while client-a plays
// a motion, rounds of four concurrent 7 MiB requests from clients
// that do not control the box (and send no client id in their metadata, as a client nobody here
// wrote) are each refused FAILED_PRECONDITION quickly, and the box's memory does not grow by what
// they sent (4 x 7 MiB a round; the box reads 64 KiB of each).
TEST(AbuseTest, MachineBoxRefusesLargeRequestsOfAClientWithoutControlUnread) {
  auto box = StartUnderLimit("machinebox", {"--plaintext", "--listen", "127.0.0.1:0",
                                            "--metrics-listen", "none", "--can", "virtual"});
  ASSERT_NE(box, nullptr);
  auto stub = v1::MachineBoxService::NewStub(NewChannel(box->address()));
  v1::MachineBoxState state;
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    ASSERT_TRUE(stub->GetState(&context, {}, &state).ok());
  }
  grpc::ClientContext a_context;
  a_context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::ExecuteTrajectoryRequest a_request;
  a_request.set_client_id("client-a");
  *a_request.mutable_trajectory() = Hold(state, 30.0);
  auto a_reader = stub->ExecuteTrajectory(&a_context, a_request);
  v1::ExecutionFeedback feedback;
  ASSERT_TRUE(a_reader->Read(&feedback)) << "client-a's motion plays";

  v1::ExecuteTrajectoryRequest big;
  *big.mutable_trajectory() = Hold(state, 18 * 60.0);
  ASSERT_GT(big.ByteSizeLong(), 6u << 20);
  ASSERT_LT(big.ByteSizeLong(), 8u << 20) << "under the box's message limit: the handler decides";
  const long rss_before = testing::ProcStatusKb(box->pid(), "VmRSS");
  constexpr int kRounds = 3, kConcurrent = 4;
  std::vector<grpc::Status> statuses(kRounds * kConcurrent);
  std::vector<double> seconds(kRounds * kConcurrent);
  long rss_peak = rss_before;
  for (int round = 0; round < kRounds; ++round) {
    std::vector<std::thread> intruders;
    for (int k = 0; k < kConcurrent; ++k) {
      const int i = round * kConcurrent + k;
      intruders.emplace_back([&, i] {
        v1::ExecuteTrajectoryRequest request = big;
        request.set_client_id(absl::StrCat("intruder-", i));
        auto intruder = v1::MachineBoxService::NewStub(NewChannel(box->address()));
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
        const auto start = Clock::now();
        auto reader = intruder->ExecuteTrajectory(&context, request);
        v1::ExecutionFeedback f;
        while (reader->Read(&f)) {
        }
        statuses[static_cast<size_t>(i)] = reader->Finish();
        seconds[static_cast<size_t>(i)] =
            std::chrono::duration<double>(Clock::now() - start).count();
      });
    }
    for (std::thread& t : intruders) t.join();
    rss_peak = std::max(rss_peak, testing::ProcStatusKb(box->pid(), "VmRSS"));
  }
  a_context.TryCancel();
  while (a_reader->Read(&feedback)) {
  }
  (void)a_reader->Finish();
  std::printf(
      "%d x %d refused %zu-byte ExecuteTrajectory calls: box RSS %ld -> %ld kB; slowest "
      "refusal %.3f s\n",
      kRounds, kConcurrent, big.ByteSizeLong(), rss_before, rss_peak,
      *std::max_element(seconds.begin(), seconds.end()));
  for (size_t i = 0; i < statuses.size(); ++i) {
    EXPECT_EQ(statuses[i].error_code(), grpc::StatusCode::FAILED_PRECONDITION)
        << i << ": " << statuses[i].error_message();
    EXPECT_THAT(statuses[i].error_message(), ::testing::HasSubstr("controlled by 'client-a'"));
    EXPECT_LT(seconds[i], 5.0) << i;
  }
  // One round's requests are 28 MiB: read, they cost the box that and more (the README's "Under
  // abuse" table has both figures).
  EXPECT_LT(rss_peak - rss_before, 8 * 1024) << "kB";
}

}  // namespace
}  // namespace vrc
