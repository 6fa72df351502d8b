// Network faults between the real services (issue 14, item 8), on loopback through
// testing::FaultProxy: between the planner and its pod, and between a client (or the planner)
// and the machine box. What must hold:
//   - planner <-> pods: a plan either completes with the same result as without the fault, or
//     fails with a clear status (its code and a message) within its deadline;
//   - client <-> box: a setpoint stream cut or held back halts the arm through the box's
//     watchdog, and nothing moves after a refusal.
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/testing/fault_proxy.h"
#include "internal/testing/service_process.h"
#include "tests/pick_place_pods.h"
#include "vrc/v1/machinebox.grpc.pb.h"

namespace vrc {
namespace {

using ::testing::AnyOf;
using testing::Bin;
using testing::Exec;
using testing::ExecResult;
using testing::FaultProxy;
using testing::Faults;
using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

int PortOf(const std::string& address) { return std::stoi(address.substr(address.rfind(':') + 1)); }

std::unique_ptr<testing::ServiceProcess> StartService(const std::string& program,
                                                      std::vector<std::string> args) {
  for (const char* a : {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none"}) {
    args.push_back(a);
  }
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> p =
      testing::ServiceProcess::Start(Bin(program), std::move(args));
  EXPECT_TRUE(p.ok()) << p.status();
  return p.ok() ? *std::move(p) : nullptr;
}

// hmi's result of a plan (--json), and how long it took.
struct PlanRun {
  ExecResult exec;
  nlohmann::json json;
  double seconds = 0;
};

PlanRun Plan(const std::string& planner, const std::string& flags) {
  PlanRun run;
  const auto start = Clock::now();
  run.exec = Exec(absl::StrCat(Bin("hmi"), " plan --planner ", planner,
                               " --scenario pick-place --json ", flags, " 2>/dev/null"));
  run.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  run.json = nlohmann::json::parse(run.exec.out, nullptr, /*allow_exceptions=*/false);
  return run;
}

// Pods and planners, once for the suite: one pod; a planner that reaches it directly (the
// reference) and one through the proxy.
class PlannerPodFaults : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    absl::StatusOr<cli::Problem> problem = testing::LoadPickPlace();
    ASSERT_TRUE(problem.ok()) << problem.status();
    absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod = testing::StartPod(*problem, 2);
    ASSERT_TRUE(pod.ok()) << pod.status();
    pod_ = pod->release();
    absl::StatusOr<std::unique_ptr<FaultProxy>> proxy = FaultProxy::Start(PortOf(pod_->address()));
    ASSERT_TRUE(proxy.ok()) << proxy.status();
    proxy_ = proxy->release();
    direct_ = StartService("planner", {"--scenario", "pick-place", "--collision", "batch",
                                       "--collision-target", "ipv4:" + pod_->address()})
                  .release();
    proxied_ = StartService("planner", {"--scenario", "pick-place", "--collision", "batch",
                                        "--collision-target", "ipv4:" + proxy_->address()})
                   .release();
    ASSERT_NE(direct_, nullptr);
    ASSERT_NE(proxied_, nullptr);
  }
  static void TearDownTestSuite() {
    delete proxied_;
    delete direct_;
    delete proxy_;
    delete pod_;
  }
  void SetUp() override {
    ASSERT_NE(proxied_, nullptr);
    proxy_->Set(Faults{});
  }

  // The plan through the proxy equals the direct one: every trajectory point and the counts.
  static void ExpectSamePlan(const PlanRun& faulted, const PlanRun& reference) {
    ASSERT_EQ(reference.exec.exit_code, 0) << reference.exec.out;
    ASSERT_EQ(faulted.exec.exit_code, 0) << faulted.exec.out;
    EXPECT_EQ(faulted.json["trajectory"]["points"], reference.json["trajectory"]["points"]);
    EXPECT_EQ(faulted.json["tree_size"], reference.json["tree_size"]);
    EXPECT_EQ(faulted.json["collision_queries"], reference.json["collision_queries"]);
  }
  // Either the same plan, or a clear failure (a status code and message) within the deadline.
  static void ExpectSameOrClearFailure(const PlanRun& faulted, const PlanRun& reference,
                                       double deadline_s) {
    EXPECT_LT(faulted.seconds, deadline_s + 3) << faulted.exec.out;
    if (faulted.exec.exit_code == 0) {
      ExpectSamePlan(faulted, reference);
      return;
    }
    ASSERT_TRUE(faulted.json.is_object()) << faulted.exec.out;
    EXPECT_FALSE(faulted.json["success"].get<bool>());
    EXPECT_THAT(
        faulted.json["error"].get<std::string>(),
        AnyOf(HasSubstr("UNAVAILABLE: "), HasSubstr("DEADLINE_EXCEEDED: "), HasSubstr("ABORTED: ")))
        << faulted.exec.out;
  }

  static testing::ServiceProcess* pod_;
  static FaultProxy* proxy_;
  static testing::ServiceProcess* direct_;
  static testing::ServiceProcess* proxied_;
};
testing::ServiceProcess* PlannerPodFaults::pod_ = nullptr;
FaultProxy* PlannerPodFaults::proxy_ = nullptr;
testing::ServiceProcess* PlannerPodFaults::direct_ = nullptr;
testing::ServiceProcess* PlannerPodFaults::proxied_ = nullptr;

TEST_F(PlannerPodFaults, DelayAndABandwidthCapChangeTheTimeNotThePlan) {
  const PlanRun reference = Plan(direct_->address(), "--type connect --seed 3");
  const PlanRun clean = Plan(proxied_->address(), "--type connect --seed 3");
  ExpectSamePlan(clean, reference);
  proxy_->Set({.delay_ms = 2, .bytes_per_s = 2'000'000, .cut_after_bytes = -1, .blackhole = false});
  const PlanRun slow = Plan(proxied_->address(), "--type connect --seed 3");
  ExpectSamePlan(slow, reference);
  EXPECT_GT(slow.json["planning_time_s"].get<double>(), clean.json["planning_time_s"].get<double>())
      << "the delay must show in the time (else the proxy was not in the path)";
  EXPECT_GT(proxy_->bytes_forwarded(), 0);
}

TEST_F(PlannerPodFaults, ConnectionsCutMidPlanGiveTheSamePlanOrAClearError) {
  const PlanRun reference = Plan(direct_->address(), "--type rrt --seed 4");
  // Every connection dies after 64 kB: the RRT's plan sends megabytes, so it is cut many times.
  proxy_->Set({.delay_ms = 0, .bytes_per_s = 0, .cut_after_bytes = 64 * 1024, .blackhole = false});
  const int64_t accepted_before = proxy_->connections_accepted();
  const PlanRun cut = Plan(proxied_->address(), "--type rrt --seed 4 --deadline-s 30");
  ExpectSameOrClearFailure(cut, reference, 30);
  EXPECT_GT(proxy_->connections_accepted(), accepted_before) << "the planner reconnected";
  std::printf("cut after 64 kB: exit %d in %.2f s, %ld connections\n", cut.exec.exit_code,
              cut.seconds, static_cast<long>(proxy_->connections_accepted() - accepted_before));
}

TEST_F(PlannerPodFaults, ResetsMidPlanGiveTheSamePlanOrAClearError) {
  const PlanRun reference = Plan(direct_->address(), "--type rrt --seed 4");
  std::atomic<bool> done{false};
  std::thread resetter([&] {
    // A reset every 200 ms while the plan runs.
    while (!done.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      proxy_->ResetAll();
    }
  });
  const PlanRun reset = Plan(proxied_->address(), "--type rrt --seed 4 --deadline-s 30");
  done.store(true);
  resetter.join();
  ExpectSameOrClearFailure(reset, reference, 30);
  std::printf("resets every 200 ms: exit %d in %.2f s\n", reset.exec.exit_code, reset.seconds);
}

TEST_F(PlannerPodFaults, ABlackholedPodEndsThePlanWithinItsDeadline) {
  // A connection that swallows everything: no answer ever comes, and none is refused.
  proxy_->Set({.delay_ms = 0, .bytes_per_s = 0, .cut_after_bytes = -1, .blackhole = true});
  const PlanRun lost = Plan(proxied_->address(), "--type connect --seed 3 --deadline-s 3");
  EXPECT_EQ(lost.exec.exit_code, 1) << lost.exec.out;
  ASSERT_TRUE(lost.json.is_object()) << lost.exec.out;
  EXPECT_THAT(lost.json["error"].get<std::string>(),
              AnyOf(HasSubstr("DEADLINE_EXCEEDED: "), HasSubstr("UNAVAILABLE: ")));
  EXPECT_LT(lost.seconds, 3 + 3) << "the plan must end at its deadline, not the checker's";
  // Lifted, the same planner plans again (its channel recovers).
  proxy_->Set(Faults{});
  const PlanRun after = Plan(proxied_->address(), "--type connect --seed 3 --deadline-s 30");
  EXPECT_EQ(after.exec.exit_code, 0) << after.exec.out;
}

// The machine box behind the proxy: a client streams setpoints through it.
class BoxFaults : public ::testing::Test {
 protected:
  void SetUp() override {
    box_ = StartService("machinebox", {"--can", "virtual"});
    ASSERT_NE(box_, nullptr);
    absl::StatusOr<std::unique_ptr<FaultProxy>> proxy = FaultProxy::Start(PortOf(box_->address()));
    ASSERT_TRUE(proxy.ok()) << proxy.status();
    proxy_ = *std::move(proxy);
    direct_ = v1::MachineBoxService::NewStub(
        grpc::CreateChannel(box_->address(), grpc::InsecureChannelCredentials()));
    proxied_ = v1::MachineBoxService::NewStub(
        grpc::CreateChannel(proxy_->address(), grpc::InsecureChannelCredentials()));
  }
  v1::MachineBoxState State() {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    v1::MachineBoxState state;
    EXPECT_TRUE(direct_->GetState(&context, v1::GetStateRequest(), &state).ok());
    return state;
  }
  static std::vector<double> Values(const v1::JointVector& v) {
    return {v.values().begin(), v.values().end()};
  }
  // Setpoint i of a ramp of joint 1 from `start` at 0.02 rad/s (the first names the client).
  static v1::SetpointMessage Setpoint(const std::vector<double>& start, int i) {
    v1::SetpointMessage m;
    if (i == 0) m.set_client_id("fault-test");
    m.set_sequence(i);
    std::vector<double> q = start;
    q[0] += 0.0005 * i;
    for (double v : q) m.mutable_positions()->add_values(v);
    return m;
  }
  // After setpoint i: the first kAhead go at once (the box queues them), then one per cycle, so
  // that a busy test machine's late wake-ups do not starve the box (the watchdog is about the
  // network, not this process's scheduling).
  static constexpr int kAhead = 8;
  static void Pace(int i) {
    if (i >= kAhead) std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  // Streams `cycles` setpoints through the proxy, one per 25 ms, moving joint 1 slowly away from
  // the measured start; then applies `fault` and keeps sending for 1 s. Returns the call's
  // status.
  grpc::Status StreamThenFault(int cycles, const Faults& fault) {
    const std::vector<double> start = Values(State().measured());
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    auto stream = proxied_->StreamSetpoints(&context);
    std::thread reader([&] {
      v1::StreamFeedback feedback;
      while (stream->Read(&feedback)) {
      }
    });
    for (int i = 0; i < cycles + 40; ++i) {
      if (i == cycles) proxy_->Set(fault);
      if (!stream->Write(Setpoint(start, i))) break;
      Pace(i);
    }
    context.TryCancel();
    reader.join();
    return stream->Finish();
  }

  // A cut or a long hold-up of the stream halts the arm through the watchdog (FAULT, the reason
  // named) and nothing moves afterwards.
  void ExpectHaltedByTheWatchdog(const v1::MachineBoxState& state) {
    EXPECT_EQ(state.state(), v1::MACHINE_STATE_FAULT) << state.ShortDebugString();
    EXPECT_THAT(state.fault_reason(), HasSubstr("watchdog")) << state.fault_reason();
    const std::vector<double> halted = Values(state.measured());
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_EQ(Values(State().measured()), halted) << "the arm moved after the halt";
  }

  std::unique_ptr<testing::ServiceProcess> box_;
  std::unique_ptr<FaultProxy> proxy_;
  std::unique_ptr<v1::MachineBoxService::Stub> direct_;
  std::unique_ptr<v1::MachineBoxService::Stub> proxied_;
};

TEST_F(BoxFaults, ABlackholedStreamTripsTheWatchdog) {
  const std::vector<double> start = Values(State().measured());
  StreamThenFault(20, {.delay_ms = 0, .bytes_per_s = 0, .cut_after_bytes = -1, .blackhole = true});
  const v1::MachineBoxState state = State();
  EXPECT_GT(state.measured().values(0), start[0]) << "the stream moved the arm before the fault";
  ExpectHaltedByTheWatchdog(state);
}

TEST_F(BoxFaults, AStreamHeldBackLongerThanTheWatchdogTripsIt) {
  // 300 ms on each chunk: more than the box's 4 stall cycles (100 ms) without a setpoint.
  StreamThenFault(20,
                  {.delay_ms = 300, .bytes_per_s = 0, .cut_after_bytes = -1, .blackhole = false});
  ExpectHaltedByTheWatchdog(State());
}

TEST_F(BoxFaults, AResetStreamTripsTheWatchdogOrEndsTheStream) {
  const std::vector<double> start = Values(State().measured());
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  auto stream = proxied_->StreamSetpoints(&context);
  std::thread reader([&] {
    v1::StreamFeedback feedback;
    while (stream->Read(&feedback)) {
    }
  });
  for (int i = 0; i < 20; ++i) {
    if (!stream->Write(Setpoint(start, i))) {
      reader.join();
      const grpc::Status early = stream->Finish();
      FAIL() << "the stream ended before the reset, at setpoint " << i << ": " << early.error_code()
             << " " << early.error_message();
    }
    Pace(i);
  }
  const auto reset_at = Clock::now();
  proxy_->ResetAll();
  reader.join();
  const grpc::Status status = stream->Finish();
  EXPECT_LT(Clock::now() - reset_at, std::chrono::seconds(5)) << "the reset went unnoticed";
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
  // The box saw its client vanish: the stream ends and the arm comes to rest (a client's
  // cancellation is a controlled halt) or the watchdog trips; either way it stops.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const v1::MachineBoxState state = State();
  EXPECT_THAT(state.state(), AnyOf(v1::MACHINE_STATE_IDLE, v1::MACHINE_STATE_FAULT))
      << state.ShortDebugString();
  const std::vector<double> rest = Values(state.measured());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(Values(State().measured()), rest) << "the arm moved after its client was gone";
}

TEST_F(BoxFaults, ARefusedStreamMovesNothingEvenWhenDelayed) {
  proxy_->Set({.delay_ms = 50, .bytes_per_s = 0, .cut_after_bytes = -1, .blackhole = false});
  const v1::MachineBoxState before = State();
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  auto stream = proxied_->StreamSetpoints(&context);
  v1::SetpointMessage m;
  m.set_client_id("fault-test");
  m.set_sequence(0);
  for (double v : Values(before.measured())) m.mutable_positions()->add_values(v + 1.0);  // a jump
  stream->Write(m);
  stream->WritesDone();
  v1::StreamFeedback feedback;
  while (stream->Read(&feedback)) {
  }
  const grpc::Status status = stream->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << status.error_message();
  EXPECT_THAT(status.error_message(), HasSubstr("stream starts at"));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(Values(State().measured()), Values(before.measured())) << "a refused stream moved";
}

// The planner commands the box through the proxy (hmi move): a slow link changes nothing of the
// motion; a blackholed one ends the move within its deadline with nothing moved.
TEST_F(BoxFaults, ThePlannersMoveThroughADelayedLinkRunsAndThroughABlackholeMovesNothing) {
  auto planner =
      StartService("planner", {"--scenario", "pick-place", "--machinebox", proxy_->address()});
  ASSERT_NE(planner, nullptr);
  const std::string move = absl::StrCat(Bin("hmi"), " move --planner ", planner->address(),
                                        " --scenario pick-place --type ptp --goal-joints "
                                        "0.2,-0.2,0.3,0,0.2,0 --deadline-s 20 2>&1");
  proxy_->Set({.delay_ms = 20, .bytes_per_s = 0, .cut_after_bytes = -1, .blackhole = false});
  const ExecResult slow = Exec(move);
  EXPECT_EQ(slow.exit_code, 0) << slow.out;
  EXPECT_THAT(slow.out, HasSubstr("executed"));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the drives settle
  const v1::MachineBoxState settled = State();
  const std::vector<double> there = Values(settled.measured());
  EXPECT_NEAR(there[0], 0.2, 0.01);

  proxy_->Set({.delay_ms = 0, .bytes_per_s = 0, .cut_after_bytes = -1, .blackhole = true});
  const auto start = Clock::now();
  const ExecResult lost =
      Exec(absl::StrCat(Bin("hmi"), " move --planner ", planner->address(),
                        " --scenario pick-place --type ptp --goal-joints 0,0,0,0,0,0 "
                        "--deadline-s 3 2>&1"));
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_EQ(lost.exit_code, 1) << lost.out;
  EXPECT_THAT(lost.out, AnyOf(HasSubstr("DEADLINE_EXCEEDED"), HasSubstr("Deadline Exceeded"),
                              HasSubstr("UNAVAILABLE")));
  EXPECT_LT(seconds, 3 + 3) << lost.out;
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const v1::MachineBoxState after = State();
  EXPECT_EQ(Values(after.setpoint()), Values(settled.setpoint())) << "a setpoint went out";
  for (size_t j = 0; j < there.size(); ++j) {
    // Still, up to the simulated drive's last settling (far below any motion).
    EXPECT_NEAR(after.measured().values(static_cast<int>(j)), there[j], 1e-6)
        << "joint " << j << ": the arm moved through a blackholed link";
  }
}

}  // namespace
}  // namespace vrc
