// The real machinebox binary on the virtual bus (a simulated PowerCube arm), driven over gRPC and
// by `hmi execute`: the setpoints it puts on the bus (read back from its --can-log candump file)
// are the trajectory's; refused trajectories put no SETMOVE frame on the bus; one controlling
// client at a time; a stalled setpoint stream trips the watchdog (HALT on the bus, Reset
// needed); health; SIGTERM exits 0. No wall-clock asserts: frames, statuses and counts only,
// with generous deadlines.
#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_join.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "internal/canbus/candump.h"
#include "internal/machinebox_service/machinebox_client.h"
#include "internal/metrics/http_get.h"
#include "internal/metrics/prometheus_text.h"
#include "internal/testing/service_process.h"
#include "vrc/v1/machinebox.grpc.pb.h"

namespace vrc {
namespace {

using testing::Bin;
using ::testing::HasSubstr;

constexpr double kCycleS = 0.025;

// SETMOVE FSTEP to one module: SET base 0x0E0 + id, [0x0B 0x06 position(f32 LE) time(u16)].
struct Step {
  int module = 0;
  float position = 0;
};

std::vector<Step> StepsIn(const std::vector<canbus::LoggedFrame>& frames) {
  std::vector<Step> out;
  for (const canbus::LoggedFrame& f : frames) {
    const canbus::CanFrame& c = f.timed.frame;
    if (c.extended || c.id <= 0x0E0 || c.id > 0x0E0 + 31 || c.dlc < 6) continue;
    if (c.data[0] != 0x0B || c.data[1] != 0x06) continue;
    Step s;
    s.module = static_cast<int>(c.id - 0x0E0);
    std::memcpy(&s.position, &c.data[2], sizeof(float));
    out.push_back(s);
  }
  return out;
}

// HALT broadcast 0x100 [02 00].
int HaltsIn(const std::vector<canbus::LoggedFrame>& frames) {
  int n = 0;
  for (const canbus::LoggedFrame& f : frames) {
    const canbus::CanFrame& c = f.timed.frame;
    if (!c.extended && c.id == 0x100 && c.dlc >= 1 && c.data[0] == 0x02) ++n;
  }
  return n;
}

grpc::ClientContext* WithDeadline(grpc::ClientContext* c, double s = 30) {
  c->set_deadline(std::chrono::system_clock::now() +
                  std::chrono::milliseconds(static_cast<int64_t>(s * 1000)));
  return c;
}

// Joint 0 from `from` to `to` along (1 - cos) over duration_s, the others at 0, sampled at the
// cycle (analytic velocities and accelerations).
v1::Trajectory Move(int num_joints, double from, double to, double duration_s,
                    const std::vector<std::string>& names) {
  v1::Trajectory t;
  for (const std::string& n : names) t.add_joint_names(n);
  t.set_cycle_s(kCycleS);
  const int samples = static_cast<int>(std::lround(duration_s / kCycleS));
  const double h = to - from, w = M_PI / duration_s;
  for (int k = 0; k <= samples; ++k) {
    const double time = k * kCycleS;
    v1::TrajectoryPoint* p = t.add_points();
    p->set_time_from_start_s(time);
    for (int j = 0; j < num_joints; ++j) {
      const bool moving = j == 0 && k < samples;
      p->add_positions(j == 0 ? from + h * 0.5 * (1 - std::cos(w * time)) : 0.0);
      p->add_velocities(moving ? h * 0.5 * w * std::sin(w * time) : 0.0);
      p->add_accelerations(moving ? h * 0.5 * w * w * std::cos(w * time) : 0.0);
    }
  }
  return t;
}

class MachineBoxTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    log_path_ = ::testing::TempDir() + "/machinebox_" + name + ".log";
    std::remove(log_path_.c_str());
    absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> box = testing::ServiceProcess::Start(
        Bin("machinebox"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none",
                            "--can", "virtual", "--can-log", log_path_, "--stall-cycles", "4"});
    ASSERT_TRUE(box.ok()) << box.status();
    box_ = *std::move(box);
    channel_ = grpc::CreateChannel(box_->address(), grpc::InsecureChannelCredentials());
    stub_ = v1::MachineBoxService::NewStub(channel_);
    grpc::ClientContext c;
    ASSERT_TRUE(stub_->GetState(WithDeadline(&c), v1::GetStateRequest(), &state_).ok());
    ASSERT_EQ(state_.joint_names_size(), 6);
    for (const std::string& n : state_.joint_names()) names_.push_back(n);
  }

  std::vector<canbus::LoggedFrame> Log() {
    absl::StatusOr<std::vector<canbus::LoggedFrame>> frames = canbus::ReadCandumpFile(log_path_);
    EXPECT_TRUE(frames.ok()) << frames.status();
    return frames.ok() ? *frames : std::vector<canbus::LoggedFrame>{};
  }

  // Starts ExecuteTrajectory of `t` for `client` on `context` (given a 60 s deadline).
  std::unique_ptr<grpc::ClientReader<v1::ExecutionFeedback>> StartExecute(
      grpc::ClientContext* context, const std::string& client, const v1::Trajectory& t) {
    v1::ExecuteTrajectoryRequest r;
    r.set_client_id(client);
    *r.mutable_trajectory() = t;
    return stub_->ExecuteTrajectory(WithDeadline(context, 60), r);
  }

  // Runs ExecuteTrajectory to its end; the feedback count in *feedback.
  grpc::Status Execute(const std::string& client, const v1::Trajectory& t,
                       int* feedback = nullptr) {
    grpc::ClientContext context;
    auto reader = StartExecute(&context, client, t);
    v1::ExecutionFeedback f;
    int n = 0;
    while (reader->Read(&f)) ++n;
    if (feedback != nullptr) *feedback = n;
    return reader->Finish();
  }

  // Starts a 4 s motion of joint 1 to 0.3 rad, sends `signal` once it moves, and expects the
  // motion to end short of its end (CANCELLED "trajectory stopped before its end").
  void SignalDuringAMotion(int signal) {
    grpc::ClientContext context;
    auto reader = StartExecute(&context, "client-a", Move(6, 0.0, 0.3, 4.0, names_));
    v1::ExecutionFeedback f;
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(reader->Read(&f));  // moving
    box_->Signal(signal);
    while (reader->Read(&f)) {
    }
    const grpc::Status s = reader->Finish();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::CANCELLED) << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr("trajectory stopped before its end"));
  }

  v1::MachineBoxState State() {
    grpc::ClientContext c;
    v1::MachineBoxState s;
    EXPECT_TRUE(stub_->GetState(WithDeadline(&c), v1::GetStateRequest(), &s).ok());
    return s;
  }

  std::string log_path_;
  std::unique_ptr<testing::ServiceProcess> box_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::MachineBoxService::Stub> stub_;
  v1::MachineBoxState state_;
  std::vector<std::string> names_;
};

TEST_F(MachineBoxTest, ExecutesATrajectoryAndItsSetpointsAreOnTheBus) {
  EXPECT_EQ(state_.state(), v1::MACHINE_STATE_IDLE);
  EXPECT_EQ(state_.controlled_by(), "");
  ASSERT_EQ(state_.measured().values_size(), 6);
  for (double q : state_.measured().values()) EXPECT_NEAR(q, 0.0, 1e-6);

  const v1::Trajectory t = Move(6, 0.0, 0.2, 1.0, names_);
  int feedback = 0;
  const grpc::Status s = Execute("test-a", t, &feedback);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_GE(feedback, t.points_size() - 1);
  const v1::MachineBoxState after = State();
  EXPECT_EQ(after.state(), v1::MACHINE_STATE_IDLE);
  EXPECT_EQ(after.controlled_by(), "");  // the lease ended with the call
  EXPECT_NEAR(after.measured().values(0), 0.2, 1e-3);

  box_->Signal(SIGTERM);
  absl::StatusOr<int> code = box_->Wait(30);
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(*code, 0);

  const std::vector<Step> steps = StepsIn(Log());
  std::vector<float> module1;
  for (const Step& st : steps) {
    if (st.module == 1) module1.push_back(st.position);
    if (st.module != 1) {
      EXPECT_NEAR(st.position, 0.0f, 1e-6f) << "module " << st.module;
    }
  }
  ASSERT_GE(module1.size(), static_cast<size_t>(t.points_size() - 1));
  // Every sample of the trajectory went to module 1 (float precision on the wire), in order.
  size_t at = 0;
  for (int k = 1; k < t.points_size(); ++k) {
    const double q = t.points(k).positions(0);
    while (at < module1.size() && std::abs(module1[at] - q) > 2e-6) ++at;
    ASSERT_LT(at, module1.size()) << "trajectory point " << k << " (" << q << ") not sent";
  }
}

TEST_F(MachineBoxTest, RefusedTrajectoriesPutNothingOnTheBus) {
  const double upper = state_.limits(0).upper();
  struct Case {
    std::string what;
    v1::Trajectory t;
    grpc::StatusCode code;
    std::string message;
  };
  std::vector<Case> cases;
  {
    Case c{"over the upper limit", Move(6, 0.0, upper + 0.3, 10.0, names_),
           grpc::StatusCode::INVALID_ARGUMENT, "joint '" + names_[0] + "' position"};
    cases.push_back(c);
  }
  {
    v1::Trajectory t = Move(6, 0.0, 0.1, 0.5, names_);
    t.mutable_points(3)->set_positions(2, std::nan(""));
    cases.push_back(
        {"NaN", t, grpc::StatusCode::INVALID_ARGUMENT, "trajectory.points[3].positions[2] is NaN"});
  }
  {
    v1::Trajectory t = Move(6, 0.0, 0.1, 0.5, names_);
    t.mutable_points(2)->mutable_positions()->RemoveLast();
    cases.push_back({"wrong joint count", t, grpc::StatusCode::INVALID_ARGUMENT,
                     "trajectory.points[2].positions has 5 joint values"});
  }
  cases.push_back({"not at the measured position", Move(6, 0.3, 0.4, 0.5, names_),
                   grpc::StatusCode::FAILED_PRECONDITION,
                   "trajectory starts at 0.3 but the measured position is 0"});
  {
    v1::Trajectory t;
    for (const std::string& n : names_) t.add_joint_names(n);
    cases.push_back({"empty", t, grpc::StatusCode::INVALID_ARGUMENT, "trajectory has no points"});
  }
  for (const Case& c : cases) {
    int feedback = -1;
    const grpc::Status s = Execute("test-a", c.t, &feedback);
    EXPECT_EQ(s.error_code(), c.code) << c.what << ": " << s.error_message();
    EXPECT_THAT(s.error_message(), HasSubstr(c.message)) << c.what;
    EXPECT_EQ(feedback, 0) << c.what;
    if (c.what == "over the upper limit") {
      EXPECT_THAT(s.error_message(), HasSubstr("point "));
    }
  }
  EXPECT_EQ(State().state(), v1::MACHINE_STATE_IDLE);
  box_->Signal(SIGTERM);
  absl::StatusOr<int> code = box_->Wait(30);
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(*code, 0);
  const std::vector<canbus::LoggedFrame> frames = Log();
  EXPECT_GT(frames.size(), 0u);  // the box did talk to the modules (discovery, state, watchdog)
  EXPECT_EQ(StepsIn(frames).size(), 0u);
}

TEST_F(MachineBoxTest, ASecondClientIsRefusedWhileOneControls) {
  grpc::ClientContext a_context;
  auto reader = StartExecute(&a_context, "client-a", Move(6, 0.0, 0.3, 4.0, names_));
  v1::ExecutionFeedback f;
  ASSERT_TRUE(reader->Read(&f));  // client-a's motion runs

  EXPECT_EQ(State().controlled_by(), "client-a");
  const grpc::Status b = Execute("client-b", Move(6, 0.0, 0.1, 0.5, names_));
  EXPECT_EQ(b.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(b.error_message(), HasSubstr("controlled by 'client-a'"));
  {
    grpc::ClientContext c;
    v1::ControlRequest pause;
    pause.set_client_id("client-b");
    v1::CommandResponse resp;
    const grpc::Status s = stub_->Pause(WithDeadline(&c), pause, &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_THAT(s.error_message(), HasSubstr("controlled by 'client-a'"));
  }
  {
    grpc::ClientContext c;
    v1::ControlRequest empty;
    v1::CommandResponse resp;
    const grpc::Status s = stub_->Pause(WithDeadline(&c), empty, &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_THAT(s.error_message(), HasSubstr("client_id is empty"));
  }
  {
    // Stop is accepted from anyone (safety): client-a's trajectory ends before its end.
    grpc::ClientContext c;
    v1::StopRequest stop;
    stop.set_client_id("client-b");
    v1::CommandResponse resp;
    const grpc::Status s = stub_->Stop(WithDeadline(&c), stop, &resp);
    EXPECT_TRUE(s.ok()) << s.error_message();
  }
  while (reader->Read(&f)) {
  }
  const grpc::Status a = reader->Finish();
  EXPECT_EQ(a.error_code(), grpc::StatusCode::CANCELLED) << a.error_message();
  EXPECT_THAT(a.error_message(), HasSubstr("stopped before its end"));
  const v1::MachineBoxState s = State();
  EXPECT_EQ(s.state(), v1::MACHINE_STATE_IDLE);
  EXPECT_EQ(s.controlled_by(), "");
  EXPECT_LT(s.measured().values(0), 0.29);  // it stopped short of the goal
}

TEST_F(MachineBoxTest, AStalledStreamTripsTheWatchdog) {
  grpc::ClientContext context;
  WithDeadline(&context, 60);
  auto stream = stub_->StreamSetpoints(&context);
  for (int k = 0; k < 3; ++k) {
    v1::SetpointMessage m;
    if (k == 0) m.set_client_id("streamer");
    m.set_sequence(k);
    for (int j = 0; j < 6; ++j) m.mutable_positions()->add_values(0.0);
    m.set_client_send_time_unix_ns(absl::ToUnixNanos(absl::Now()));
    ASSERT_TRUE(stream->Write(m));
  }
  // Then silence: the box must tell us it stalled.
  v1::StreamFeedback f;
  bool played = false, faulted = false;
  std::string reason;
  int halts_at_fault = 0;
  while (stream->Read(&f)) {
    if (f.stream_sequence() >= 0) played = true;
    if (f.state() == v1::MACHINE_STATE_FAULT) {
      faulted = true;
      reason = f.fault_reason();
      halts_at_fault = HaltsIn(Log());
      stream->WritesDone();
      break;
    }
  }
  EXPECT_TRUE(played);
  ASSERT_TRUE(faulted);
  EXPECT_THAT(reason, HasSubstr("stalled"));
  while (stream->Read(&f)) {
  }
  const grpc::Status s = stream->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::ABORTED) << s.error_message();
  EXPECT_THAT(s.error_message(),
              HasSubstr("no setpoint for more than the stall limit of 4 cycles"));
  EXPECT_THAT(s.error_message(), HasSubstr("Reset first"));
  EXPECT_GE(halts_at_fault, 1);  // HALT went out on the bus before we were told

  // Nothing moves until Reset.
  EXPECT_EQ(State().state(), v1::MACHINE_STATE_FAULT);
  const grpc::Status refused = Execute("streamer", Move(6, 0.0, 0.1, 0.5, names_));
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  {
    grpc::ClientContext c;
    v1::ControlRequest reset;
    reset.set_client_id("streamer");
    v1::CommandResponse resp;
    const grpc::Status r = stub_->Reset(WithDeadline(&c), reset, &resp);
    ASSERT_TRUE(r.ok()) << r.error_message();
    EXPECT_EQ(resp.state().state(), v1::MACHINE_STATE_IDLE);
  }
  const grpc::Status again = Execute("streamer", Move(6, 0.0, 0.1, 0.5, names_));
  EXPECT_TRUE(again.ok()) << again.error_message();
}

// The planner's client (rpc::MachineBoxClient) whose stream stalls: its observer blocks for 20
// cycles, so the writer, paced by the feedback, sends nothing. The box's watchdog trips; the
// client must see ABORTED naming the stall, not CANCELLED (which it would get if it kept its side
// open until the box gave up waiting and cancelled the call).
TEST_F(MachineBoxTest, AClientWhoseStreamStallsIsToldAbortedWithTheStall) {
  rpc::MachineBoxClient client(box_->address());
  int seen = 0;
  const absl::StatusOr<rpc::ExecutionSummary> r = client.Stream(
      Move(6, 0.0, 0.1, 1.0, names_), "staller", 1, [&](const v1::ExecutionProgress&) {
        if (++seen == 3) std::this_thread::sleep_for(std::chrono::milliseconds(500));
        return true;
      });
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kAborted) << r.status();
  EXPECT_THAT(r.status().message(), HasSubstr("setpoint stream stalled for 5 cycles: no setpoint "
                                              "for more than the stall limit of 4 cycles, the "
                                              "watchdog halted the arm"));
  EXPECT_THAT(r.status().message(), HasSubstr("Reset first"));
  EXPECT_GE(HaltsIn(Log()), 1);
  EXPECT_EQ(State().state(), v1::MACHINE_STATE_FAULT);
}

TEST_F(MachineBoxTest, HealthIsServing) {
  auto health = grpc::health::v1::Health::NewStub(channel_);
  for (const std::string service : {"", "vrc.v1.MachineBoxService"}) {
    grpc::ClientContext c;
    grpc::health::v1::HealthCheckRequest req;
    req.set_service(service);
    grpc::health::v1::HealthCheckResponse resp;
    ASSERT_TRUE(health->Check(WithDeadline(&c), req, &resp).ok()) << service;
    EXPECT_EQ(resp.status(), grpc::health::v1::HealthCheckResponse::SERVING) << service;
  }
}

TEST_F(MachineBoxTest, HmiExecuteExitCodes) {
  auto write_plan = [&](const std::string& name, const v1::Trajectory& t) {
    const std::string path = ::testing::TempDir() + "/machinebox_" + name + ".json";
    std::ofstream out(path);
    out << "{\"success\": true, \"trajectory\": {\"joint_names\": [";
    for (int j = 0; j < t.joint_names_size(); ++j) {
      out << (j ? "," : "") << "\"" << t.joint_names(j) << "\"";
    }
    out << "], \"cycle_s\": " << t.cycle_s() << ", \"points\": [";
    for (int k = 0; k < t.points_size(); ++k) {
      const v1::TrajectoryPoint& p = t.points(k);
      out << (k ? "," : "") << "{\"time_from_start_s\": " << p.time_from_start_s()
          << ", \"positions\": [";
      for (int j = 0; j < p.positions_size(); ++j) {
        out << (j ? "," : "") << std::setprecision(17) << p.positions(j);
      }
      out << "], \"velocities\": [";
      for (int j = 0; j < p.velocities_size(); ++j) {
        out << (j ? "," : "") << std::setprecision(17) << p.velocities(j);
      }
      out << "]}";
    }
    out << "]}}\n";
    return path;
  };
  const std::string hmi = Bin("hmi") + " execute --machinebox " + box_->address() + " ";
  const std::string good = write_plan("good", Move(6, 0.0, 0.1, 0.5, names_));
  testing::ExecResult ok = testing::Exec(hmi + "--quiet " + good);
  EXPECT_EQ(ok.exit_code, 0) << ok.out;
  EXPECT_THAT(ok.out, HasSubstr("executed 21 points"));

  // Refused by the box (it is now at 0.1, the plan starts at 0.0 ... at 0.3): exit 1, its words.
  const std::string far = write_plan("far", Move(6, 0.3, 0.4, 0.5, names_));
  testing::ExecResult refused = testing::Exec(hmi + far + " 2>&1");
  EXPECT_EQ(refused.exit_code, 1) << refused.out;
  EXPECT_THAT(refused.out, HasSubstr("measured position"));

  testing::ExecResult usage = testing::Exec(Bin("hmi") + " execute " + good + " 2>&1");
  EXPECT_EQ(usage.exit_code, 2) << usage.out;
  EXPECT_THAT(usage.out, HasSubstr("--machinebox"));
  testing::ExecResult missing =
      testing::Exec(hmi + ::testing::TempDir() + "/no_such_plan.json 2>&1");
  EXPECT_EQ(missing.exit_code, 2) << missing.out;
  EXPECT_THAT(missing.out, HasSubstr("cannot read"));
}

TEST_F(MachineBoxTest, SigtermDuringAMotionHaltsAndExitsZero) {
  // The arm was halted before the server drained: the motion did not run to its end.
  SignalDuringAMotion(SIGTERM);
  absl::StatusOr<int> code = box_->Wait(30);
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(*code, 0);
  const std::vector<canbus::LoggedFrame> frames = Log();
  EXPECT_GE(HaltsIn(frames), 1);
  // Stopped short of the goal: no step to module 1 beyond 0.29.
  for (const Step& st : StepsIn(frames)) {
    if (st.module == 1) {
      EXPECT_LT(st.position, 0.29f);
    }
  }
}

// A client may name itself in the call's metadata (rpc::kClientIdMetadata, as MachineBoxClient
// does) so that control is judged before its request is read; the request must then name the same
// client.
TEST_F(MachineBoxTest, TheClientNamedInTheMetadataMustBeTheRequestsOwn) {
  grpc::ClientContext context;
  context.AddMetadata("vrc-client-id", "client-a");
  v1::ExecuteTrajectoryRequest r;
  r.set_client_id("client-b");
  *r.mutable_trajectory() = Move(6, 0.0, 0.1, 0.5, names_);
  auto reader = stub_->ExecuteTrajectory(WithDeadline(&context), r);
  v1::ExecutionFeedback f;
  EXPECT_FALSE(reader->Read(&f));
  const grpc::Status s = reader->Finish();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_THAT(s.error_message(), HasSubstr("client_id 'client-b' is not the 'client-a'"));
  EXPECT_TRUE(StepsIn(Log()).empty());
}

// The box takes messages up to 8 MiB (about 20 minutes of a 6-joint trajectory at 25 ms): a
// 25-minute one is refused by the transport with RESOURCE_EXHAUSTED before any handler runs, and
// nothing reaches the bus; a 10-minute one is taken (and checked, then played or refused).
TEST_F(MachineBoxTest, AMessageOverTheBoxsLimitIsRefusedUnparsed) {
  const v1::Trajectory big = Move(6, 0.0, 0.3, 25 * 60.0, names_);
  ASSERT_GT(big.ByteSizeLong(), 8u << 20);
  int feedback = 0;
  const grpc::Status s = Execute("client-a", big, &feedback);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_EQ(feedback, 0);
  EXPECT_TRUE(StepsIn(Log()).empty());
  const v1::Trajectory long_one = Move(6, 0.0, 0.3, 10 * 60.0, names_);
  ASSERT_LT(long_one.ByteSizeLong(), 8u << 20);
  grpc::ClientContext stop_context;
  auto reader = StartExecute(&stop_context, "client-a", long_one);
  v1::ExecutionFeedback f;
  EXPECT_TRUE(reader->Read(&f)) << "the 10-minute trajectory is played";
  stop_context.TryCancel();
  while (reader->Read(&f)) {
  }
  reader->Finish();
}

// SIGUSR1 halts the arm as the Stop RPC does (a way to stop it that needs no new connection, for
// when the box accepts none), and the box goes on serving: the same channel then sees it idle.
TEST_F(MachineBoxTest, SigusrOneHaltsTheMotionAndTheBoxServesOn) {
  SignalDuringAMotion(SIGUSR1);
  // The controlled stop ends at rest, idle (not FAULT), and the box answers on the same channel.
  v1::MachineState state = State().state();
  for (int i = 0; i < 100 && state != v1::MACHINE_STATE_IDLE; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    state = State().state();
  }
  EXPECT_EQ(state, v1::MACHINE_STATE_IDLE);
  // Stopped short of the goal.
  for (const Step& st : StepsIn(Log())) {
    if (st.module == 1) {
      EXPECT_LT(st.position, 0.29f);
    }
  }
  EXPECT_EQ(box_->Wait(0).status().code(), absl::StatusCode::kDeadlineExceeded) << "still runs";
}

// SIGTERM while clients hold the box's calls open and idle: a setpoint stream that has sent
// nothing yet (its handler waits for the first message) and one that stalled the box into FAULT
// and keeps its side open (the box waits for it to close), beside an idle channel. The box halts
// the arm (HALT broadcast to every module, in the log after the signal), ends those calls and exits
// 0 well within its 5 s grace period (the bound is generous: it only tells "prompt" from "waited
// out the grace period").
TEST_F(MachineBoxTest, SigtermWithIdleOpenStreamsHaltsAndExitsPromptly) {
  grpc::ClientContext silent_context;
  WithDeadline(&silent_context, 60);
  auto silent = stub_->StreamSetpoints(&silent_context);  // sends nothing
  grpc::ClientContext stalled_context;
  WithDeadline(&stalled_context, 60);
  auto stalled = stub_->StreamSetpoints(&stalled_context);
  v1::SetpointMessage m;
  m.set_client_id("stalled");
  m.set_sequence(0);
  for (int j = 0; j < 6; ++j) m.mutable_positions()->add_values(0.0);
  ASSERT_TRUE(stalled->Write(m));
  v1::StreamFeedback f;
  bool faulted = false;
  while (!faulted && stalled->Read(&f)) faulted = f.state() == v1::MACHINE_STATE_FAULT;
  ASSERT_TRUE(faulted);
  // Now the box waits for the stalled client to close its side (it does not), the silent one
  // for a first message: both idle.
  const int halts_before = HaltsIn(Log());

  const auto signalled = std::chrono::steady_clock::now();
  box_->Signal(SIGTERM);
  absl::StatusOr<int> code = box_->Wait(30);
  const double exit_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - signalled).count();
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(*code, 0);
  std::fprintf(stderr, "machinebox exited %.3f s after SIGTERM\n", exit_s);
  EXPECT_LT(exit_s, 3.0) << "the box waited for its idle calls instead of ending them";
  EXPECT_GT(HaltsIn(Log()), halts_before);  // halted on the signal, before it exited
  while (silent->Read(&f)) {
  }
  const grpc::Status s = silent->Finish();
  EXPECT_FALSE(s.ok());
  while (stalled->Read(&f)) {
  }
  (void)stalled->Finish();
}

TEST_F(MachineBoxTest, MetricsAreExported) {
  // This fixture's box has metrics off; start one with them on.
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> box = testing::ServiceProcess::Start(
      Bin("machinebox"),
      {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0"});
  ASSERT_TRUE(box.ok()) << box.status();
  auto stub = v1::MachineBoxService::NewStub(
      grpc::CreateChannel((*box)->address(), grpc::InsecureChannelCredentials()));
  {
    grpc::ClientContext c;
    v1::ExecuteTrajectoryRequest r;
    r.set_client_id("metrics");
    *r.mutable_trajectory() = Move(6, 0.0, 0.05, 0.5, names_);
    auto reader = stub->ExecuteTrajectory(WithDeadline(&c), r);
    v1::ExecutionFeedback f;
    while (reader->Read(&f)) {
    }
    const grpc::Status s = reader->Finish();
    ASSERT_TRUE(s.ok()) << s.error_message();
  }
  const testing::ExecResult scrape =
      testing::Exec("curl -s http://" + (*box)->metrics_address() + "/metrics");
  ASSERT_EQ(scrape.exit_code, 0);
  for (const char* name :
       {"vrc_machinebox_cycle_period_seconds_count", "vrc_machinebox_cycle_jitter_seconds_count",
        "vrc_machinebox_setpoint_transport_latency_seconds",
        "vrc_machinebox_setpoint_queueing_latency_seconds", "vrc_machinebox_can_frames_sent_total",
        "vrc_machinebox_can_send_errors_total", "vrc_machinebox_watchdog_trips_total",
        "vrc_machinebox_faults_total", "vrc_machinebox_missed_cycles_total"}) {
    EXPECT_THAT(scrape.out, HasSubstr(name));
  }
  EXPECT_THAT(scrape.out, ::testing::Not(HasSubstr("vrc_machinebox_can_frames_sent_total 0\n")));
}

TEST_F(MachineBoxTest, PauseResumeAndSpeedOverrideOfTheController) {
  grpc::ClientContext context;
  auto reader = StartExecute(&context, "client-a", Move(6, 0.0, 0.3, 4.0, names_));
  v1::ExecutionFeedback f;
  ASSERT_TRUE(reader->Read(&f));
  auto command = [&](const std::string& what, double percent) {
    grpc::ClientContext c;
    v1::CommandResponse resp;
    WithDeadline(&c);
    if (what == "override") {
      v1::SetSpeedOverrideRequest o;
      o.set_client_id("client-a");
      o.set_percent(percent);
      return stub_->SetSpeedOverride(&c, o, &resp);
    }
    v1::ControlRequest q;
    q.set_client_id("client-a");
    return what == "pause" ? stub_->Pause(&c, q, &resp) : stub_->Resume(&c, q, &resp);
  };
  const grpc::Status over = command("override", 150);
  EXPECT_EQ(over.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(over.error_message(), HasSubstr("150"));
  EXPECT_TRUE(command("override", 50).ok());
  EXPECT_EQ(State().speed_override_percent(), 50);
  ASSERT_TRUE(command("pause", 0).ok());
  // The time scale ramps to 0 and stays there while paused.
  int at_rest = 0;
  while (at_rest < 5 && reader->Read(&f)) at_rest = f.time_scale() == 0 ? at_rest + 1 : 0;
  ASSERT_EQ(at_rest, 5);
  EXPECT_TRUE(State().paused());
  ASSERT_TRUE(command("resume", 0).ok());
  bool moving_again = false;
  while (!moving_again && reader->Read(&f)) moving_again = f.time_scale() > 0;
  EXPECT_TRUE(moving_again);
  EXPECT_TRUE(command("override", 100).ok());
  while (reader->Read(&f)) {
  }
  const grpc::Status done = reader->Finish();
  EXPECT_TRUE(done.ok()) << done.error_message();
  EXPECT_NEAR(State().measured().values(0), 0.3, 1e-3);
  // Pause with no trajectory playing is refused.
  const grpc::Status idle = command("pause", 0);
  EXPECT_EQ(idle.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << idle.error_message();
}

TEST_F(MachineBoxTest, AStreamPlaysItsSetpointsAndEndsWhenClosed) {
  const v1::Trajectory t = Move(6, 0.0, 0.1, 1.0, names_);
  grpc::ClientContext context;
  WithDeadline(&context, 60);
  auto stream = stub_->StreamSetpoints(&context);
  // All queued ahead (the box plays one per cycle), then the send side is closed.
  for (int k = 0; k < t.points_size(); ++k) {
    v1::SetpointMessage m;
    if (k == 0) m.set_client_id("streamer");
    m.set_sequence(k);
    *m.mutable_positions()->mutable_values() = t.points(k).positions();
    m.set_client_send_time_unix_ns(absl::ToUnixNanos(absl::Now()));
    ASSERT_TRUE(stream->Write(m));
  }
  ASSERT_TRUE(stream->WritesDone());
  v1::StreamFeedback f;
  int64_t last_played = -1;
  while (stream->Read(&f)) {
    if (f.stream_sequence() >= 0) last_played = f.stream_sequence();
  }
  const grpc::Status s = stream->Finish();
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(last_played, t.points_size() - 1);
  const v1::MachineBoxState st = State();
  EXPECT_EQ(st.state(), v1::MACHINE_STATE_IDLE);
  EXPECT_NEAR(st.measured().values(0), 0.1, 1e-3);
  std::vector<float> module1;
  for (const Step& step : StepsIn(Log())) {
    if (step.module == 1) module1.push_back(step.position);
  }
  ASSERT_FALSE(module1.empty());
  EXPECT_NEAR(module1.back(), 0.1f, 1e-6f);
}

// Per module id, the HOME commands (SET 0x0E0 + id [01]) in the log, and whether each came before
// the first WATCHDOG broadcast (0x100 [07]: the cycle's first frame, sent once the box started).
struct Homes {
  std::vector<int> per_module = std::vector<int>(7, 0);
  bool all_before_the_first_cycle = true;
};
Homes HomesIn(const std::vector<canbus::LoggedFrame>& frames) {
  Homes h;
  bool cycling = false;
  for (const canbus::LoggedFrame& f : frames) {
    const canbus::CanFrame& c = f.timed.frame;
    if (c.extended || c.dlc < 1) continue;
    if (c.id == 0x100 && c.data[0] == 0x07) cycling = true;
    if (c.id > 0x0E0 && c.id <= 0x0E0 + 6 && c.dlc == 1 && c.data[0] == 0x01) {
      ++h.per_module[c.id - 0x0E0];
      if (cycling) h.all_before_the_first_cycle = false;
    }
  }
  return h;
}

// --home: HOME to every module at start, and the box serves only once they all report homed (the
// simulated modules drive to 0 at half their top speed; the arm starts elsewhere). Without it no
// HOME goes out and the arm stays where it stood.
TEST(MachineBoxStart, HomeSendsHomeToEveryModuleAndWaitsForThem) {
  const std::string away = "0.3,-0.2,0.25,0.1,-0.15,0.2";
  for (const bool home : {true, false}) {
    const std::string log_path =
        ::testing::TempDir() + "/machinebox_home_" + (home ? "on" : "off") + ".log";
    std::remove(log_path.c_str());
    std::vector<std::string> args = {"--plaintext", "--listen",  "127.0.0.1:0", "--metrics-listen",
                                     "none",        "--can-log", log_path,      "--initial-joints",
                                     away};
    if (home) args.push_back("--home");
    absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> box =
        testing::ServiceProcess::Start(Bin("machinebox"), args);
    ASSERT_TRUE(box.ok()) << box.status();
    auto stub = v1::MachineBoxService::NewStub(
        grpc::CreateChannel((*box)->address(), grpc::InsecureChannelCredentials()));
    grpc::ClientContext c;
    v1::MachineBoxState state;
    ASSERT_TRUE(stub->GetState(WithDeadline(&c), v1::GetStateRequest(), &state).ok());
    ASSERT_EQ(state.measured().values_size(), 6);
    EXPECT_EQ(state.state(), v1::MACHINE_STATE_IDLE);
    const std::vector<double> from = {0.3, -0.2, 0.25, 0.1, -0.15, 0.2};
    for (int j = 0; j < 6; ++j) {
      // Homed: at 0 already when the box first answers (it waited); else where it started.
      EXPECT_NEAR(state.measured().values(j), home ? 0.0 : from[static_cast<size_t>(j)], 1e-6)
          << (home ? "--home" : "no --home") << " joint " << j;
    }
    (*box)->Signal(SIGTERM);
    absl::StatusOr<int> code = (*box)->Wait(30);
    ASSERT_TRUE(code.ok()) << code.status();
    EXPECT_EQ(*code, 0);
    absl::StatusOr<std::vector<canbus::LoggedFrame>> frames = canbus::ReadCandumpFile(log_path);
    ASSERT_TRUE(frames.ok()) << frames.status();
    const Homes h = HomesIn(*frames);
    for (int m = 1; m <= 6; ++m) {
      EXPECT_EQ(h.per_module[static_cast<size_t>(m)], home ? 1 : 0) << "module " << m;
    }
    EXPECT_TRUE(h.all_before_the_first_cycle);
  }
}

// Start refusals: exit code 1 and a message naming the problem.
TEST(MachineBoxStart, RefusesSilentModulesAndACycleTheBusCannotCarry) {
  const testing::ExecResult silent = testing::Exec(
      Bin("machinebox") +
      " --plaintext --listen 127.0.0.1:0 --metrics-listen none --simulate-silent 2,5 2>&1");
  EXPECT_EQ(silent.exit_code, 1) << silent.out;
  EXPECT_THAT(silent.out, HasSubstr("cannot start"));
  EXPECT_THAT(silent.out, HasSubstr("2, 5"));
  EXPECT_THAT(silent.out, ::testing::Not(HasSubstr("listening on")));

  // The budget is checked before the interface is opened, so this needs no CAN interface.
  const testing::ExecResult budget =
      testing::Exec(Bin("machinebox") +
                    " --plaintext --listen 127.0.0.1:0 --metrics-listen none --can socketcan:vcan0 "
                    "--cycle-ms 2 2>&1");
  EXPECT_EQ(budget.exit_code, 1) << budget.out;
  EXPECT_THAT(budget.out, HasSubstr("--cycle-ms 2: 6 modules need 38 frames per cycle"));

  const testing::ExecResult range =
      testing::Exec(Bin("machinebox") + " --plaintext --metrics-listen none --cycle-ms 60 2>&1");
  EXPECT_EQ(range.exit_code, 2) << range.out;
  EXPECT_THAT(range.out, HasSubstr("--cycle-ms 60 outside 1..50"));

  const testing::ExecResult modules = testing::Exec(
      Bin("machinebox") +
      " --plaintext --metrics-listen none --modules 1:0:1,2:0:2,3:0:1,4:0:1,5:0:1,6:0:1 2>&1");
  EXPECT_EQ(modules.exit_code, 2) << modules.out;
  EXPECT_THAT(modules.out, HasSubstr("'2:0:2': sign 2 must be 1 or -1"));
}

// --mlock: auto (the default) runs on unlocked where the container forbids locking, and says so
// in vrc_machinebox_memory_locked; required refuses to start then; a bad value is a usage error.
TEST(MachineBoxStart, MlockRequiredRefusesToStartUnlockedAndAutoRunsOn) {
  const testing::ExecResult bad =
      testing::Exec(Bin("machinebox") + " --plaintext --metrics-listen none --mlock always 2>&1");
  EXPECT_EQ(bad.exit_code, 2) << bad.out;
  EXPECT_THAT(bad.out, HasSubstr("--mlock 'always' is none of auto, required, off"));
  // A bounded RLIMIT_MEMLOCK without CAP_IPC_LOCK, as in a container (as root, setpriv takes the
  // capability out of the bounding set; another user has none to lose).
  std::vector<std::string> limited = {"/usr/bin/prlimit", "--memlock=65536:65536",
                                      Bin("machinebox")};
  if (geteuid() == 0) {
    limited.insert(limited.begin(), {"/usr/bin/setpriv", "--bounding-set=-ipc_lock"});
  }
  const std::string limited_command = absl::StrJoin(limited, " ");
  const testing::ExecResult required = testing::Exec(
      limited_command +
      " --plaintext --listen 127.0.0.1:0 --metrics-listen none --mlock required 2>&1");
  EXPECT_EQ(required.exit_code, 1) << required.out;
  EXPECT_THAT(required.out, HasSubstr("--mlock required: memory not locked (RLIMIT_MEMLOCK is "
                                      "65536 bytes, not unlimited, and no CAP_IPC_LOCK)"));
  EXPECT_THAT(required.out, ::testing::Not(HasSubstr("listening on")));

  std::vector<std::string> args(limited.begin() + 1, limited.end());
  args.insert(args.end(),
              {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0"});
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> box =
      testing::ServiceProcess::Start(limited.front(), args);
  ASSERT_TRUE(box.ok()) << box.status();
  absl::StatusOr<std::string> page = metrics::HttpGet((*box)->metrics_address(), "/metrics", 5.0);
  ASSERT_TRUE(page.ok()) << page.status();
  absl::StatusOr<double> locked = metrics::ParseSample(*page, "vrc_machinebox_memory_locked");
  ASSERT_TRUE(locked.ok()) << locked.status();
  EXPECT_EQ(*locked, 0);
}

}  // namespace
}  // namespace vrc
