// The whole chain, real binaries on loopback (port 0): hmi move -> planner (--collision batch on a
// collisiond pod, --machinebox) -> machinebox (--can virtual, a simulated PowerCube arm, candump
// log in a temp dir). What the arm did is read back from the candump log: the SETMOVE (FSTEP)
// frames, decoded with the drives' PowerCube codec and mapped module -> joint with the box's
// default mapping (module id j + 1 is joint j, offset 0, sign 1), must be the planned
// trajectory's samples in order, and refused moves must put no SETMOVE on the bus. No wall-clock
// asserts: exit codes, messages, frames.
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/canbus/candump.h"
#include "internal/drives/powercube_protocol.h"
#include "internal/testing/service_process.h"
#include "vrc/v1/machinebox.grpc.pb.h"
#include "vrc/v1/planner.grpc.pb.h"

namespace vrc {
namespace {

using testing::Bin;
using testing::Exec;
using testing::ExecResult;
using ::testing::HasSubstr;
using testing::ReadFile;

constexpr int kJoints = 6;

// The following error the simulated arm justifies. Its modules end each FSTEP on its target
// (libm5api's moveStep: at the position when the step time is over) with headroom over the
// plan's 100 % limits, so what is left is the box's cycle timing: a step that starts late by d
// leaves the joint short by its velocity times d. Measured on the Pick & Place moves: 0.0016 to
// 0.021 rad at load 5 (cycle gaps up to 41 ms at the 25 ms cycle). The bound: the fastest joint of
// these moves (1 rad/s) short by two cycles of lateness (50 ms).
constexpr double kMaxFollowingError = 0.05;

// The box's setpoints as joint vectors, one per cycle that sent steps: every SETMOVE FSTEP frame
// of the log, decoded by the PowerCube codec, module id m -> joint m - 1.
std::vector<std::vector<double>> SetpointsIn(const std::vector<canbus::LoggedFrame>& frames) {
  std::vector<std::vector<double>> per_joint(kJoints);
  for (const canbus::LoggedFrame& f : frames) {
    absl::StatusOr<drives::powercube::Request> r = drives::powercube::DecodeRequest(f.timed.frame);
    if (!r.ok() || r->broadcast || r->query) continue;  // answers and broadcasts
    if (r->command != drives::powercube::Command::kSetMove ||
        r->sub != static_cast<uint8_t>(drives::powercube::MotionType::kFStep) || r->dlc < 6) {
      continue;
    }
    if (r->module_id < 1 || r->module_id > kJoints) continue;
    per_joint[static_cast<size_t>(r->module_id - 1)].push_back(r->F32At(2));
  }
  std::vector<std::vector<double>> out;
  for (size_t k = 0; k < per_joint[0].size(); ++k) {
    std::vector<double> q;
    for (int j = 0; j < kJoints; ++j) {
      const auto& steps = per_joint[static_cast<size_t>(j)];
      q.push_back(k < steps.size() ? steps[k] : std::nan(""));
    }
    out.push_back(q);
  }
  return out;
}

double MaxDiff(const std::vector<double>& a, const nlohmann::json& b) {
  double m = 0;
  for (size_t j = 0; j < a.size(); ++j) {
    const double d = std::abs(a[j] - b[j].get<double>());
    m = std::isnan(d) ? INFINITY : std::max(m, d);
  }
  return m;
}

// The scenario's A (data/scenarios/pick-place.yaml), where the simulated arm starts.
const std::string kA = "1.5707963267948966,0.5226,1.2266,0,1.3923926535897935,0";

class ChainEndToEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // One log per process: ctest runs each test of this suite in a process of its own, at the
    // same time as others.
    log_path_ =
        new std::string(absl::StrCat(::testing::TempDir(), "/chain_e2e.", getpid(), ".candump"));
    std::remove(log_path_->c_str());
    auto pod = testing::ServiceProcess::Start(
        Bin("collisiond"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none"});
    ASSERT_TRUE(pod.ok()) << pod.status();
    pod_ = pod->release();
    auto box = testing::ServiceProcess::Start(
        Bin("machinebox"),
        {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none", "--can", "virtual",
         "--can-log", *log_path_, "--stall-cycles", "4", "--initial-joints", kA});
    ASSERT_TRUE(box.ok()) << box.status();
    box_ = box->release();
    auto planner = testing::ServiceProcess::Start(
        Bin("planner"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none",
                         "--collision", "batch", "--collision-target", "ipv4:" + pod_->address(),
                         "--machinebox", box_->address()});
    ASSERT_TRUE(planner.ok()) << planner.status();
    planner_ = planner->release();
  }
  static void TearDownTestSuite() {
    delete planner_;
    delete box_;
    delete pod_;
    delete log_path_;
    planner_ = nullptr;
    box_ = nullptr;
    pod_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(planner_, nullptr);
    ASSERT_NE(box_, nullptr);
    stub_ = v1::MachineBoxService::NewStub(
        grpc::CreateChannel(box_->address(), grpc::InsecureChannelCredentials()));
    // On the 2 shared cores the box's cycle thread can be starved past the modules' watchdog
    // period (a box matter, not this chain's): such a fault is reset so that it does not fail
    // every later test; it is printed, and any fault during a move still fails that move.
    const v1::MachineBoxState s = State();
    if (s.state() == v1::MACHINE_STATE_FAULT) {
      std::fprintf(stderr, "chain_e2e_test: box in FAULT before the test (%s): Reset\n",
                   s.fault_reason().c_str());
      ASSERT_TRUE(Reset().ok());
    }
  }

  grpc::Status Reset() {
    grpc::ClientContext c;
    c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::ControlRequest reset;
    reset.set_client_id("chain-test");
    v1::CommandResponse response;
    return stub_->Reset(&c, reset, &response);
  }

  // At the joints' full speed, as the demo moves (steps at exactly the top speed must pass the
  // simulated modules' check after the float32 rounding of the CAN setpoints).
  static std::string Move(const std::string& flags) {
    return Bin("hmi") + " move --planner " + planner_->address() + " --scenario pick-place " +
           flags + " 2>&1";
  }

  std::vector<std::vector<double>> Setpoints() {
    absl::StatusOr<std::vector<canbus::LoggedFrame>> frames = canbus::ReadCandumpFile(*log_path_);
    EXPECT_TRUE(frames.ok()) << frames.status();
    return frames.ok() ? SetpointsIn(*frames) : std::vector<std::vector<double>>{};
  }

  v1::MachineBoxState State() {
    grpc::ClientContext c;
    c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::MachineBoxState s;
    const grpc::Status status = stub_->GetState(&c, v1::GetStateRequest(), &s);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return s;
  }

  // The box's state once every measured joint is within 0.001 of its setpoint (polled; the bound
  // of 60 s only ends a hung test, it is not a timing check).
  v1::MachineBoxState AtRest() {
    v1::MachineBoxState s = State();
    for (int i = 0; i < 2400; ++i) {
      bool rest = s.measured().values_size() == s.setpoint().values_size();
      for (int j = 0; rest && j < s.measured().values_size(); ++j) {
        rest = std::abs(s.measured().values(j) - s.setpoint().values(j)) <= 0.001;
      }
      if (rest) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
      s = State();
    }
    return s;
  }

  // Runs `hmi move` (exit 0 expected) and checks that the setpoints it added to the bus are the
  // planned trajectory's points (written by --out), in order, and nothing else.
  void MoveAndCheckTheBus(const std::string& name, const std::string& flags) {
    const std::string out = ::testing::TempDir() + "/chain_e2e_" + name + ".json";
    const v1::MachineBoxState at_start = State();
    ASSERT_NE(at_start.state(), v1::MACHINE_STATE_FAULT) << at_start.fault_reason();
    const size_t before = Setpoints().size();
    const ExecResult run = Exec(Move(flags + " --out " + out));
    ASSERT_EQ(run.exit_code, 0) << run.out;
    EXPECT_THAT(run.out, HasSubstr("executed on machine box " + box_->address()));
    // The arm followed the plan: the largest following error the box reported (previous
    // setpoint - measured, every joint and cycle) within kMaxFollowingError.
    const size_t at_error = run.out.find("max following error ");
    ASSERT_NE(at_error, std::string::npos) << run.out;
    const double following_error = std::stod(run.out.substr(at_error + 20));
    std::fprintf(stderr, "chain_e2e_test: %s: max following error %.6f rad\n", name.c_str(),
                 following_error);
    EXPECT_LE(following_error, kMaxFollowingError) << name << ": " << run.out;
    const nlohmann::json plan = nlohmann::json::parse(ReadFile(out));
    ASSERT_TRUE(plan["success"].get<bool>()) << plan.dump();
    const nlohmann::json& points = plan["trajectory"]["points"];
    ASSERT_GE(points.size(), 2u);

    // The plan started from where the arm was (the box's measured joints, within the start
    // tolerance of the setpoint it held).
    const std::vector<std::vector<double>> all = Setpoints();
    ASSERT_GT(all.size(), before);
    const std::vector<std::vector<double>> sent(all.begin() + static_cast<std::ptrdiff_t>(before),
                                                all.end());
    // Float32 on the wire: positions of a few rad are exact to ~3e-7.
    constexpr double kWire = 2e-6;
    // Every planned point after the start was sent, in order.
    size_t at = 0;
    for (size_t k = 1; k < points.size(); ++k) {
      while (at < sent.size() && MaxDiff(sent[at], points[k]["positions"]) > kWire) ++at;
      ASSERT_LT(at, sent.size()) << name << ": trajectory point " << k << " not on the bus";
    }
    // And nothing else was: every setpoint on the bus is a planned point, or the box holding the
    // arm at the start (within its start tolerance) while a stream's first setpoint is on its way.
    for (size_t c = 0; c < sent.size(); ++c) {
      if (MaxDiff(sent[c], points[0]["positions"]) <= 0.005) continue;
      double nearest = INFINITY;
      for (const nlohmann::json& p : points) {
        nearest = std::min(nearest, MaxDiff(sent[c], p["positions"]));
      }
      ASSERT_LE(nearest, kWire) << name << ": setpoint " << c << " is not on the planned path";
    }
    // The arm ends at the goal once the simulated drives caught up with the last setpoint.
    const v1::MachineBoxState after = AtRest();
    EXPECT_EQ(after.state(), v1::MACHINE_STATE_IDLE);
    ASSERT_EQ(after.measured().values_size(), kJoints);
    std::vector<double> measured(after.measured().values().begin(),
                                 after.measured().values().end());
    EXPECT_LE(MaxDiff(measured, points[points.size() - 1]["positions"]), 0.005) << name;
  }

  static std::string* log_path_;
  static testing::ServiceProcess* pod_;
  static testing::ServiceProcess* box_;
  static testing::ServiceProcess* planner_;
  std::unique_ptr<v1::MachineBoxService::Stub> stub_;
};
std::string* ChainEndToEnd::log_path_ = nullptr;
testing::ServiceProcess* ChainEndToEnd::pod_ = nullptr;
testing::ServiceProcess* ChainEndToEnd::box_ = nullptr;
testing::ServiceProcess* ChainEndToEnd::planner_ = nullptr;

// The tests share the arm of their process's box, which starts at the scenario's A; each move is
// planned from wherever the arm is, so the tests pass alone (ctest: a process per test) and in
// any order in one process.
const std::string kTurned = "1.5707963267948966,0,0,0,0,0";
const std::string kBelowA = "1.5707963267948966,0.6,1.15,0,1.39,0";
const std::string kBesideA = "1.3,0.5226,1.2266,0,1.3924,0";

TEST_F(ChainEndToEnd, PtpMovesArePlayedOnTheBusWholeAndStreamed) {
  MoveAndCheckTheBus("ptp-whole", "--type ptp --goal-joints " + kTurned);
  MoveAndCheckTheBus("ptp-stream", "--type ptp --stream --goal-joints " + kA);
}

TEST_F(ChainEndToEnd, LinMoveIsPlayedOnTheBus) {
  MoveAndCheckTheBus("lin", "--type lin --goal-joints " + kBelowA);
}

TEST_F(ChainEndToEnd, RrtMoveIsPlayedOnTheBus) {
  MoveAndCheckTheBus("rrt", "--type rrt --seed 1 --goal-joints " + kBesideA);
}

TEST_F(ChainEndToEnd, UnaryPlanExecutesFromAStartWithinTheToleranceAndReportsIt) {
  // Plan (not PlanStream): the response carries the execution's result. The request names a start
  // 0.001 rad off the measured one: accepted, and the plan starts at the measured joints.
  const v1::MachineBoxState state = AtRest();
  ASSERT_EQ(state.measured().values_size(), kJoints);
  v1::PlanRequest request;
  request.set_type(v1::PLANNING_TYPE_PTP);
  for (int j = 0; j < kJoints; ++j) {
    request.mutable_start()->add_values(state.measured().values(j) + (j == 0 ? 0.001 : 0.0));
    request.mutable_goal_joints()->add_values(state.measured().values(j) + (j == 0 ? 0.05 : 0.0));
  }
  request.set_velocity_scaling(0.9);
  request.set_execute(v1::EXECUTE_MODE_AFTER_PLANNING);
  request.set_client_id("chain-test-unary");
  auto planner = v1::PlannerService::NewStub(
      grpc::CreateChannel(planner_->address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext c;
  c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::PlanResponse response;
  const size_t before = Setpoints().size();
  const grpc::Status s = planner->Plan(&c, request, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_TRUE(response.has_execution());
  EXPECT_EQ(response.execution().code(), 0);
  EXPECT_EQ(response.execution().mode(), v1::EXECUTE_MODE_AFTER_PLANNING);
  EXPECT_EQ(response.execution().machinebox(), box_->address());
  EXPECT_GE(response.execution().cycles(), response.trajectory().points_size() - 1);
  ASSERT_EQ(response.execution().measured_start().values_size(), kJoints);
  ASSERT_GE(response.trajectory().points_size(), 2);
  for (int j = 0; j < kJoints; ++j) {
    EXPECT_EQ(response.trajectory().points(0).positions(j),
              response.execution().measured_start().values(j))
        << "joint " << j;
  }
  EXPECT_GE(Setpoints().size() - before,
            static_cast<size_t>(response.trajectory().points_size() - 1));
}

TEST_F(ChainEndToEnd, RefusedMovesExitOneAndPutNoSetpointOnTheBus) {
  const size_t before = Setpoints().size();
  const v1::MachineBoxState state = State();
  ASSERT_EQ(state.measured().values_size(), kJoints);

  // A start that is not where the arm is: the planner refuses, naming both.
  const ExecResult mismatch =
      Exec(Move("--type ptp --start-joints 1,0,0,0,0,0 --goal-joints 0,0,0,0,0,0"));
  EXPECT_EQ(mismatch.exit_code, 1) << mismatch.out;
  EXPECT_THAT(mismatch.out,
              HasSubstr("start joint '" + state.joint_names(0) + "' = 1 but the arm is at"));
  EXPECT_THAT(mismatch.out, HasSubstr("start tolerance 0.005"));

  // A goal beyond a joint limit: the planner refuses before anything moves.
  const ExecResult beyond = Exec(Move("--type ptp --goal-joints 9,0,0,0,0,0"));
  EXPECT_EQ(beyond.exit_code, 1) << beyond.out;
  EXPECT_THAT(beyond.out, HasSubstr("goal: joint"));
  EXPECT_THAT(beyond.out, HasSubstr("= 9 outside"));

  // Bad usage: exit 2.
  EXPECT_EQ(Exec(Bin("hmi") + " move --scenario pick-place 2>&1").exit_code, 2);
  EXPECT_EQ(Setpoints().size(), before) << "a refused move put setpoints on the bus";
}

TEST_F(ChainEndToEnd, BoxRefusalReachesTheHmiWithTheBoxsMessage) {
  // Trip the box's stream watchdog (one setpoint, then silence): FAULT until Reset.
  const v1::MachineBoxState state = State();
  {
    grpc::ClientContext c;
    c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    auto stream = stub_->StreamSetpoints(&c);
    v1::SetpointMessage m;
    m.set_client_id("chain-test-holder");
    m.set_sequence(0);
    *m.mutable_positions() = state.setpoint();
    ASSERT_TRUE(stream->Write(m));
    v1::StreamFeedback f;
    while (stream->Read(&f)) {
    }
    const grpc::Status s = stream->Finish();
    EXPECT_FALSE(s.ok());  // ended by the box (the call is cancelled once it tripped)
  }
  ASSERT_EQ(State().state(), v1::MACHINE_STATE_FAULT);
  const size_t before = Setpoints().size();
  // A small turn of the base from wherever the arm is: the planner plans it, the box refuses it.
  std::string goal = absl::StrCat(state.measured().values(0) + 0.05);
  for (int j = 1; j < kJoints; ++j) absl::StrAppend(&goal, ",", state.measured().values(j));
  const ExecResult refused = Exec(Move("--type ptp --goal-joints " + goal));
  EXPECT_EQ(refused.exit_code, 1) << refused.out;
  EXPECT_THAT(refused.out,
              HasSubstr("machine box " + box_->address() + ": machine box is in FAULT"));
  EXPECT_EQ(Setpoints().size(), before) << "the refused trajectory put setpoints on the bus";
  const grpc::Status s = Reset();
  EXPECT_TRUE(s.ok()) << s.error_message();
}

}  // namespace
}  // namespace vrc
