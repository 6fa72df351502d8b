#include "internal/machine/motion_controller.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "internal/common/mutex.h"
#include "internal/interpolation/ptp.h"
#include "internal/machine/fake_drive_group.h"

namespace vrc::machine {
namespace {

using std::chrono::milliseconds;
using testing::FakeDriveGroup;
using ::testing::HasSubstr;

// The stream watchdog's fault (stall_cycles = 4).
constexpr char kStallReason[] =
    "setpoint stream stalled for 5 cycles: no setpoint for more than the stall limit of 4 "
    "cycles, the watchdog halted the arm";

constexpr double kCycle = 0.025;

// Two joints wired crosswise: a1 on module index 1 (id 12, offset 0.1), a2 on module index 0
// (id 11, offset 0.5, sign -1), so every test sees the mapping.
MachineConfig DefaultConfig() {
  MachineConfig c;
  c.joints.resize(2);
  c.joints[0].name = "a1";
  c.joints[0].module_index = 1;
  c.joints[0].module_id = 12;
  c.joints[0].offset = 0.1;
  c.joints[0].limits = {-2, 2, 1, 2};
  c.joints[1].name = "a2";
  c.joints[1].module_index = 0;
  c.joints[1].module_id = 11;
  c.joints[1].offset = 0.5;
  c.joints[1].sign = -1;
  c.joints[1].limits = {-1.5, 1.5, 0.8, 1.6};
  return c;
}

std::vector<drives::ModuleLimits> WideModuleLimits() {
  return {{-10, 10, 5, 10}, {-10, 10, 5, 10}};
}

// Records everything the controller reports.
class Recorder : public MachineObserver {
 public:
  void OnCycle(const CycleFeedback& f) override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    cycles_.push_back(f);
  }
  void OnStateChange(MachineState from, MachineState to, const std::string& reason) override
      ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    changes_.emplace_back(from, to, reason);
  }
  void OnCycleTiming(const CycleTiming& t) override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    timings_.push_back(t);
  }
  void OnSetpointLatency(const SetpointLatency& l) override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    latencies_.push_back(l);
  }
  std::vector<CycleFeedback> Cycles() ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return cycles_;
  }
  std::vector<std::tuple<MachineState, MachineState, std::string>> Changes()
      ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return changes_;
  }
  std::vector<CycleTiming> Timings() ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return timings_;
  }
  std::vector<SetpointLatency> Latencies() ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return latencies_;
  }

 private:
  Mutex mu_;
  std::vector<CycleFeedback> cycles_ ABSL_GUARDED_BY(mu_);
  std::vector<std::tuple<MachineState, MachineState, std::string>> changes_ ABSL_GUARDED_BY(mu_);
  std::vector<CycleTiming> timings_ ABSL_GUARDED_BY(mu_);
  std::vector<SetpointLatency> latencies_ ABSL_GUARDED_BY(mu_);
};

class MotionControllerTest : public ::testing::Test {
 protected:
  void SetUp() override { Make(DefaultConfig()); }
  void TearDown() override {
    if (controller_ != nullptr) controller_->RemoveObserver(&recorder_);
  }

  void Make(MachineConfig config) {
    if (controller_ != nullptr) controller_->RemoveObserver(&recorder_);
    controller_.reset();
    drives_ =
        std::make_unique<FakeDriveGroup>(std::vector<int>{11, 12}, WideModuleLimits(), &clock_);
    // a1 = 0 (module 1 at 0.1), a2 = 0 (module 0 at 0.5).
    drives_->SetPosition(1, 0.1);
    drives_->SetPosition(0, 0.5);
    absl::StatusOr<std::unique_ptr<MotionController>> c =
        MotionController::Create(std::move(config), *drives_, clock_);
    ASSERT_TRUE(c.ok()) << c.status();
    controller_ = *std::move(c);
    controller_->AddObserver(&recorder_);
    absl::StatusOr<LeaseToken> token = controller_->AcquireControl("test");
    ASSERT_TRUE(token.ok()) << token.status();
    token_ = *token;
  }

  // One cycle at the current time, then the clock moves on by the period.
  CycleFeedback Cycle() {
    CycleFeedback f = controller_->RunCycle();
    clock_.Advance(milliseconds(25));
    return f;
  }
  void Cycles(int n) {
    for (int i = 0; i < n; ++i) Cycle();
  }
  // Cycles until the state is `state` (at most max cycles); returns the cycles run.
  int CyclesUntil(MachineState state, int max = 2000) {
    for (int i = 1; i <= max; ++i) {
      if (Cycle().state == state) return i;
    }
    ADD_FAILURE() << "state " << MachineStateName(state) << " not reached in " << max << " cycles";
    return max;
  }

  interpolation::Trajectory Ptp(Eigen::VectorXd from, Eigen::VectorXd to) {
    interpolation::TimingOptions options;
    options.cycle_s = kCycle;
    absl::StatusOr<interpolation::Trajectory> t =
        interpolation::PlanPtp(controller_->limits(), {}, from, to, options);
    EXPECT_TRUE(t.ok()) << t.status();
    return *t;
  }

  // The recorded setpoints back in the joint frame.
  std::vector<Eigen::VectorXd> SentJoints() {
    std::vector<Eigen::VectorXd> out;
    for (const FakeDriveGroup::Sent& s : drives_->sent()) {
      out.push_back(Eigen::Vector2d(s.positions[1] - 0.1, -(s.positions[0] - 0.5)));
    }
    return out;
  }

  // Largest |acceleration| / limit over the commanded sequence (from rest, back to rest), by
  // finite differences of consecutive setpoints.
  double MaxRelativeAcceleration(const std::vector<Eigen::VectorXd>& q) {
    double worst = 0;
    Eigen::VectorXd v_prev = Eigen::VectorXd::Zero(2);
    for (size_t k = 1; k <= q.size(); ++k) {
      const Eigen::VectorXd v =
          k < q.size() ? Eigen::VectorXd((q[k] - q[k - 1]) / kCycle) : Eigen::VectorXd::Zero(2);
      for (Eigen::Index i = 0; i < 2; ++i) {
        worst = std::max(worst, std::abs(v[i] - v_prev[i]) / kCycle /
                                    controller_->limits()[static_cast<size_t>(i)].max_acceleration);
      }
      v_prev = v;
    }
    return worst;
  }

  // The same from rest, but without the final stop (for a sequence that ends still moving).
  double MaxRelativeAccelerationFromRest(const std::vector<Eigen::VectorXd>& q) {
    double worst = 0;
    Eigen::VectorXd v_prev = Eigen::VectorXd::Zero(2);
    for (size_t k = 1; k < q.size(); ++k) {
      const Eigen::VectorXd v = (q[k] - q[k - 1]) / kCycle;
      for (Eigen::Index i = 0; i < 2; ++i) {
        worst = std::max(worst, std::abs(v[i] - v_prev[i]) / kCycle /
                                    controller_->limits()[static_cast<size_t>(i)].max_acceleration);
      }
      v_prev = v;
    }
    return worst;
  }

  absl::Status Push(int64_t seq, double a1, double a2) {
    const double q[2] = {a1, a2};
    absl::StatusOr<PushOutcome> r =
        controller_->PushSetpoint(token_, seq, q, clock_.Now() - milliseconds(3));
    if (!r.ok()) return r.status();
    return *r == PushOutcome::kQueued ? absl::OkStatus() : absl::DeadlineExceededError("late");
  }

  FakeClock clock_;
  std::unique_ptr<FakeDriveGroup> drives_;
  Recorder recorder_;
  std::unique_ptr<MotionController> controller_;
  LeaseToken token_;
};

// --- Start-up ---------------------------------------------------------------------------------

TEST_F(MotionControllerTest, CreateReadsLimitsAndPositions) {
  EXPECT_EQ(controller_->limits()[0].max_velocity, 1);
  EXPECT_EQ(controller_->limits()[1].upper, 1.5);
  const MachineStatus s = controller_->status();
  EXPECT_EQ(s.state, MachineState::kIdle);
  EXPECT_EQ(s.controlled_by, "test");
  EXPECT_EQ(s.measured, (std::vector<double>{0.0, 0.0}));
  EXPECT_EQ(drives_->requests(), 1);
}

TEST_F(MotionControllerTest, ModuleLimitsNarrowTheConfiguredOnes) {
  FakeDriveGroup drives({11, 12}, {{-1, 1, 0.3, 10}, {-10, 1.1, 5, 0.5}}, &clock_);
  absl::StatusOr<std::unique_ptr<MotionController>> c =
      MotionController::Create(DefaultConfig(), drives, clock_);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_DOUBLE_EQ((*c)->limits()[0].upper, 1.0);  // module 1.1 - offset 0.1
  EXPECT_EQ((*c)->limits()[0].max_acceleration, 0.5);
  EXPECT_EQ((*c)->limits()[1].lower, -0.5);  // -(1 - 0.5)
  EXPECT_EQ((*c)->limits()[1].upper, 1.5);
  EXPECT_EQ((*c)->limits()[1].max_velocity, 0.3);
}

TEST_F(MotionControllerTest, CreateRefusesSilentModulesAndBadConfigs) {
  FakeDriveGroup drives({11, 12}, WideModuleLimits(), &clock_);
  drives.SetSilent(1, true);
  absl::StatusOr<std::unique_ptr<MotionController>> c =
      MotionController::Create(DefaultConfig(), drives, clock_);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(c.status().message(), HasSubstr("no initial state from module 12 (joint 'a1')"));

  MachineConfig bad = DefaultConfig();
  bad.joints[0].module_id = 13;
  c = MotionController::Create(bad, drives, clock_);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(c.status().message(), HasSubstr("joints[0].module_id = 13"));
  bad = DefaultConfig();
  bad.stall_cycles = 0;
  c = MotionController::Create(bad, drives, clock_);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(c.status().message(), HasSubstr("stall_cycles = 0"));
}

TEST_F(MotionControllerTest, AModuleInFaultAtStartNeedsReset) {
  FakeDriveGroup drives({11, 12}, WideModuleLimits(), &clock_);
  drives.SetPosition(1, 0.1);
  drives.SetPosition(0, 0.5);
  drives.SetFault(0, "watchdog timeout");
  absl::StatusOr<std::unique_ptr<MotionController>> c =
      MotionController::Create(DefaultConfig(), drives, clock_);
  ASSERT_TRUE(c.ok()) << c.status();
  MotionController& mc = **c;
  EXPECT_EQ(mc.status().state, MachineState::kFault);
  EXPECT_EQ(mc.status().fault_reason,
            "module 11 (joint 'a2') reports a fault: watchdog timeout; Reset first");
  absl::StatusOr<LeaseToken> token = mc.AcquireControl("x");
  ASSERT_TRUE(token.ok());
  ASSERT_TRUE(mc.Reset(*token).ok());
  mc.RunCycle();
  EXPECT_EQ(drives.resets(), 1);
  EXPECT_EQ(mc.status().state, MachineState::kIdle);
}

// --- Refused trajectories -----------------------------------------------------------------------

interpolation::Trajectory Hand(const std::vector<std::pair<double, double>>& q) {
  interpolation::Trajectory t;
  for (size_t k = 0; k < q.size(); ++k) {
    interpolation::TrajectoryPoint p;
    p.time_from_start_s = static_cast<double>(k) * kCycle;
    p.positions = Eigen::Vector2d(q[k].first, q[k].second);
    p.velocities = Eigen::Vector2d::Zero();
    p.accelerations = Eigen::Vector2d::Zero();
    t.points.push_back(p);
  }
  return t;
}

TEST_F(MotionControllerTest, RefusedTrajectoriesMoveNothing) {
  struct Case {
    std::string name;
    interpolation::Trajectory trajectory;
    absl::StatusCode code;
    std::string message;
  };
  std::vector<Case> cases;
  {
    interpolation::Trajectory t = Hand({{0, 0}, {0, 0}, {0, 0}, {2.5, 0}, {0, 0}});
    cases.push_back({"position", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: point 3 (t=0.0750 s): joint 'a1' position 2.5 outside "
                     "[-2, 2]"});
  }
  {
    interpolation::Trajectory t = Hand({{0, 0}, {0, 0}, {0, 0}, {0, 0}});
    t.points[2].velocities[0] = 5;
    cases.push_back({"velocity", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: point 2 (t=0.0500 s): joint 'a1' velocity 5 exceeds "
                     "limit 1"});
  }
  {
    interpolation::Trajectory t = Hand({{0, 0}, {0, 0}, {0, 0}});
    t.points[1].accelerations[1] = 10;
    cases.push_back({"acceleration", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: point 1 (t=0.0250 s): joint 'a2' acceleration 10 "
                     "exceeds limit 1.6"});
  }
  {
    interpolation::Trajectory t = Hand({{0, 0}, {0.1, 0}});  // 4 rad/s between the points
    cases.push_back({"finite-difference velocity", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: points 0-1 (t=0.0250 s): joint 'a1' finite-difference "
                     "velocity 4 exceeds limit 1"});
  }
  {
    interpolation::Trajectory t = Hand({{0, 0}, {0, 0}, {0.01, 0}, {0.01, 0}});
    cases.push_back({"finite-difference acceleration", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: point 1 (t=0.0250 s): joint 'a1' finite-difference "
                     "acceleration 16 exceeds limit 2"});
  }
  {
    // Stored derivatives and finite differences within the limits, but it ends at 0.12 rad/s:
    // the arm would have to stop dead after the last point.
    interpolation::Trajectory t;
    for (int k = 0; k < 4; ++k) {
      const double tt = k * kCycle;
      interpolation::TrajectoryPoint p;
      p.time_from_start_s = tt;
      p.positions = Eigen::Vector2d(0.8 * tt * tt, 0);
      p.velocities = Eigen::Vector2d(1.6 * tt, 0);
      p.accelerations = Eigen::Vector2d(1.6, 0);
      t.points.push_back(p);
    }
    cases.push_back({"not at rest", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: holding the last point (t=0.0750 s): joint 'a1' "
                     "acceleration"});
  }
  {
    interpolation::Trajectory t = Hand({{0, 0}, {0, 0}, {0, 0}});
    t.points[1].positions[1] = std::nan("");
    cases.push_back({"NaN", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: point 1: joint 'a2' has a non-finite value (q=nan"});
  }
  {
    interpolation::Trajectory t = Hand({{0, 0}, {0, 0}});
    for (interpolation::TrajectoryPoint& p : t.points) {
      p.positions = Eigen::Vector3d::Zero();
      p.velocities = Eigen::Vector3d::Zero();
      p.accelerations = Eigen::Vector3d::Zero();
    }
    cases.push_back({"joint count", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: point 0: vectors have 3/3/3 entries "
                     "(positions/velocities/accelerations), expected 2"});
  }
  {
    interpolation::Trajectory t = Hand({{0, 0}, {0, 0}, {0, 0}});
    t.points[2].time_from_start_s = t.points[1].time_from_start_s;
    cases.push_back({"times", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: point 2: time 0.025 s not after the previous point's "
                     "0.025 s"});
  }
  cases.push_back({"empty", interpolation::Trajectory{}, absl::StatusCode::kInvalidArgument,
                   "trajectory refused: trajectory has no points"});
  {
    interpolation::Trajectory t = Hand({{0, 0}, {0, 0}});
    t.joint_names = {"x", "y"};
    cases.push_back({"names", t, absl::StatusCode::kInvalidArgument,
                     "trajectory refused: its joints [x, y] are not the machine's [a1, a2]"});
  }
  cases.push_back({"start", Ptp(Eigen::Vector2d(0.3, 0), Eigen::Vector2d(1, 0)),
                   absl::StatusCode::kFailedPrecondition,
                   "joint 'a1': trajectory starts at 0.3 but the measured position is 0 (start "
                   "tolerance 0.005)"});

  for (const Case& c : cases) {
    const absl::Status s = controller_->ExecuteTrajectory(token_, c.trajectory);
    EXPECT_EQ(s.code(), c.code) << c.name << ": " << s;
    EXPECT_THAT(s.message(), HasSubstr(c.message)) << c.name;
    Cycles(3);
    EXPECT_EQ(drives_->sent_count(), 0u) << c.name;
    EXPECT_EQ(controller_->status().state, MachineState::kIdle) << c.name;
  }
  EXPECT_EQ(controller_->stats().trajectories_refused, static_cast<int64_t>(cases.size()));
  EXPECT_EQ(controller_->stats().trajectories_accepted, 0);
  EXPECT_EQ(drives_->halts(), 0);
}

// --- Playback ---------------------------------------------------------------------------------

TEST_F(MotionControllerTest, PlaybackSendsExactlyTheTrajectoryOnePointPerCycle) {
  const interpolation::Trajectory t = Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, -1));
  ASSERT_TRUE(controller_->ExecuteTrajectory(token_, t).ok());
  EXPECT_EQ(controller_->status().state, MachineState::kTrajectory);
  const MonoTime start = clock_.Now();
  size_t cycles = 0;
  for (; cycles < t.points.size(); ++cycles) {
    const CycleFeedback f = Cycle();
    EXPECT_TRUE(f.setpoint_sent);
    EXPECT_EQ(f.state,
              cycles + 1 == t.points.size() ? MachineState::kIdle : MachineState::kTrajectory)
        << cycles;
  }
  Cycles(5);  // idle: nothing more is sent
  const std::vector<FakeDriveGroup::Sent> sent = drives_->sent();
  ASSERT_EQ(sent.size(), t.points.size());
  for (size_t k = 0; k < sent.size(); ++k) {
    const Eigen::VectorXd& q = t.points[k].positions;
    EXPECT_EQ(sent[k].positions[1], q[0] + 0.1) << k;   // a1: sign +1, offset 0.1
    EXPECT_EQ(sent[k].positions[0], -q[1] + 0.5) << k;  // a2: sign -1, offset 0.5
    EXPECT_EQ(sent[k].step, absl::Milliseconds(25));
    EXPECT_EQ(sent[k].time, start + milliseconds(25) * static_cast<int>(k));
  }
  const size_t total = t.points.size() + 5;
  EXPECT_EQ(drives_->watchdogs(), static_cast<int>(total));  // idle cycles included
  EXPECT_EQ(drives_->requests(), static_cast<int>(total) + 1);
  EXPECT_EQ(drives_->last_collect_timeout(), absl::Milliseconds(10));
  const MachineStats stats = controller_->stats();
  EXPECT_EQ(stats.trajectories_completed, 1);
  EXPECT_EQ(stats.setpoints_sent, static_cast<int64_t>(t.points.size()));
  EXPECT_EQ(stats.cycles, static_cast<int64_t>(total));
  EXPECT_EQ(controller_->status().measured, (std::vector<double>{1.0, -1.0}));
  // Feedback: following error is the previous setpoint minus the measured position, which the
  // fake drives reach at once.
  const std::vector<CycleFeedback> fed_back = recorder_.Cycles();
  ASSERT_GE(fed_back.size(), 3u);
  EXPECT_EQ(fed_back[2].cycle, 2);
  EXPECT_NEAR(fed_back[2].following_error[0], t.points[1].positions[0] - t.points[2].positions[0],
              1e-15);
  const auto changes = recorder_.Changes();
  ASSERT_EQ(changes.size(), 2u);
  EXPECT_EQ(std::get<0>(changes[0]), MachineState::kIdle);
  EXPECT_EQ(std::get<1>(changes[0]), MachineState::kTrajectory);
  EXPECT_EQ(std::get<0>(changes[1]), MachineState::kTrajectory);
  EXPECT_EQ(std::get<1>(changes[1]), MachineState::kIdle);
  EXPECT_EQ(std::get<2>(changes[1]), "trajectory completed");
}

// What the RPC layer asks before it reads a trajectory or a stream: the refusals that do not
// depend on it, with the commands' own messages.
TEST_F(MotionControllerTest, PrecheckMotionGivesTheRefusalsThatNeedNoTrajectory) {
  // Idle, "test" holds control: its holder and an unknown caller pass, another client does not.
  EXPECT_TRUE(controller_->PrecheckMotion("test").ok());
  EXPECT_TRUE(controller_->PrecheckMotion("").ok());
  EXPECT_EQ(controller_->PrecheckMotion("planner").message(),
            "machine box is controlled by 'test'");
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(0.3, 0)))
          .ok());
  Cycle();
  // Busy: nobody's motion is accepted, so an unknown caller hears who controls the box.
  EXPECT_EQ(controller_->PrecheckMotion("").message(), "machine box is controlled by 'test'");
  EXPECT_EQ(controller_->PrecheckMotion("planner").message(),
            "machine box is controlled by 'test'");
  EXPECT_EQ(controller_->PrecheckMotion("test").message(), "machine box is busy: TRAJECTORY");
  CyclesUntil(MachineState::kIdle);
  ASSERT_TRUE(controller_->ReleaseControl(token_).ok());
  EXPECT_TRUE(controller_->PrecheckMotion("planner").ok());
  controller_->Shutdown();
  CyclesUntil(MachineState::kShutdown);
  EXPECT_EQ(controller_->PrecheckMotion("planner").message(), "machine box is shutting down");
}

TEST_F(MotionControllerTest, BusyWhilePlaying) {
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)))
          .ok());
  Cycles(2);
  const absl::Status s =
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)));
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s.message(), "machine box is busy: TRAJECTORY");
  EXPECT_EQ(controller_->OpenStream(token_).code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(MotionControllerTest, PauseAndResumeRampWithinTheAccelerationLimits) {
  const interpolation::Trajectory t = Ptp(Eigen::Vector2d(-1.5, 1), Eigen::Vector2d(1.5, -1));
  // Start there first.
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(-1.5, 1)))
          .ok());
  CyclesUntil(MachineState::kIdle);
  const size_t before = drives_->sent_count();
  ASSERT_TRUE(controller_->ExecuteTrajectory(token_, t).ok());
  Cycles(60);  // cruising
  ASSERT_TRUE(controller_->Pause(token_).ok());
  int to_pause = 0;
  while (!Cycle().paused) ASSERT_LT(++to_pause, 100);
  EXPECT_GT(to_pause, 5);  // it ramps down, it does not stop dead
  const size_t paused_at = drives_->sent_count();
  Cycles(10);
  // Paused: the same setpoint every cycle, the state still TRAJECTORY.
  std::vector<Eigen::VectorXd> q = SentJoints();
  ASSERT_EQ(q.size(), paused_at + 10);
  for (size_t k = paused_at; k < q.size(); ++k) EXPECT_EQ(q[k], q[paused_at - 1]);
  EXPECT_EQ(controller_->status().state, MachineState::kTrajectory);
  EXPECT_TRUE(controller_->status().paused);
  ASSERT_TRUE(controller_->Resume(token_).ok());
  CyclesUntil(MachineState::kIdle);
  q = SentJoints();
  EXPECT_EQ(q.back(), t.points.back().positions);
  EXPECT_GT(q.size() - before, t.points.size() + 10);
  const std::vector<Eigen::VectorXd> second(q.begin() + static_cast<long>(before), q.end());
  EXPECT_LE(MaxRelativeAcceleration(second), 1 + 1e-6);
  // Pause and Resume outside a trajectory.
  absl::Status s = controller_->Pause(token_);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s.message(), "no trajectory is playing (machine box is IDLE)");
  EXPECT_EQ(controller_->Resume(token_).code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(MotionControllerTest, StopDeceleratesAlongThePathThenIdles) {
  const interpolation::Trajectory t = Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1.9, -1.4));
  ASSERT_TRUE(controller_->ExecuteTrajectory(token_, t).ok());
  Cycles(50);
  ASSERT_TRUE(controller_->Stop().ok());  // no lease needed
  EXPECT_EQ(controller_->status().state, MachineState::kStopping);
  const int stop_cycles = CyclesUntil(MachineState::kIdle);
  // a1 at 1 rad/s brakes at 2 rad/s^2: 0.5 s, 20 cycles (a bit more for the search's margin).
  EXPECT_GE(stop_cycles, 20);
  EXPECT_LE(stop_cycles, 24);
  const std::vector<Eigen::VectorXd> q = SentJoints();
  EXPECT_LT(q.back()[0], 1.9 - 0.1);
  EXPECT_LE(MaxRelativeAcceleration(q), 1 + 1e-6);
  // Still on the path: a1 and a2 keep the ratio of the straight line in joint space.
  EXPECT_NEAR(q.back()[1] / q.back()[0], -1.4 / 1.9, 1e-9);
  Cycles(3);
  EXPECT_EQ(drives_->sent_count(), q.size());
  EXPECT_EQ(controller_->stats().trajectories_completed, 0);
  EXPECT_EQ(drives_->halts(), 0);  // a controlled stop, not a halt
  const auto changes = recorder_.Changes();
  ASSERT_EQ(changes.size(), 3u);
  EXPECT_EQ(std::get<1>(changes[0]), MachineState::kTrajectory);
  EXPECT_EQ(std::get<1>(changes[1]), MachineState::kStopping);
  EXPECT_EQ(std::get<1>(changes[2]), MachineState::kIdle);
  // A new motion starts from where it stopped.
  EXPECT_TRUE(controller_->ExecuteTrajectory(token_, Ptp(q.back(), Eigen::Vector2d(0, 0))).ok());
}

TEST_F(MotionControllerTest, AStopThatTakesTooLongHalts) {
  MachineConfig c = DefaultConfig();
  c.max_stop_duration = absl::Milliseconds(100);
  Make(c);
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1.9, 0)))
          .ok());
  Cycles(50);
  ASSERT_TRUE(controller_->Stop().ok());
  CyclesUntil(MachineState::kFault);
  EXPECT_EQ(controller_->status().fault_reason,
            "controlled stop did not come to rest within 100ms");
  EXPECT_EQ(drives_->halts(), 1);
}

TEST_F(MotionControllerTest, SpeedOverrideSlowsPlaybackWithinLimits) {
  absl::Status s = controller_->SetSpeedOverride(token_, 150);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "speed override 150 % outside [0, 100]");
  EXPECT_EQ(controller_->SetSpeedOverride(token_, std::nan("")).code(),
            absl::StatusCode::kInvalidArgument);

  const interpolation::Trajectory t = Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, -1));
  ASSERT_TRUE(controller_->SetSpeedOverride(token_, 50).ok());
  ASSERT_TRUE(controller_->ExecuteTrajectory(token_, t).ok());
  const int cycles = CyclesUntil(MachineState::kIdle);
  // Half speed: twice the cycles (the rounding of the last step aside).
  EXPECT_NEAR(cycles, 2 * (static_cast<int>(t.points.size()) - 1) + 1, 2);
  std::vector<Eigen::VectorXd> q = SentJoints();
  EXPECT_EQ(q.back(), t.points.back().positions);
  EXPECT_LE(MaxRelativeAcceleration(q), 1 + 1e-6);
  EXPECT_EQ(controller_->status().speed_override_percent, 50);

  // Changed while cruising: 50 -> 100 -> 20 %, each ramped.
  const size_t before = drives_->sent_count();
  ASSERT_TRUE(controller_->ExecuteTrajectory(token_, Ptp(q.back(), Eigen::Vector2d(-1, 1))).ok());
  Cycles(30);
  ASSERT_TRUE(controller_->SetSpeedOverride(token_, 100).ok());
  Cycles(20);
  EXPECT_EQ(recorder_.Cycles().back().time_scale, 1.0);
  ASSERT_TRUE(controller_->SetSpeedOverride(token_, 20).ok());
  const CycleFeedback f = Cycle();
  EXPECT_GT(f.time_scale, 0.2);  // ramping, not a jump
  CyclesUntil(MachineState::kIdle);
  q = SentJoints();
  EXPECT_EQ(q.back(), Eigen::Vector2d(-1, 1));
  const std::vector<Eigen::VectorXd> second(q.begin() + static_cast<long>(before), q.end());
  EXPECT_LE(MaxRelativeAcceleration(second), 1 + 1e-6);
}

// --- Streams ----------------------------------------------------------------------------------

TEST_F(MotionControllerTest, StreamPlaysOneSetpointPerCycle) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  EXPECT_EQ(controller_->status().state, MachineState::kStream);
  Cycles(3);  // open but not started: nothing sent, no stall
  EXPECT_EQ(drives_->sent_count(), 0u);
  // a1 accelerates at 1.6 rad/s^2 for 10 cycles and the stream ends there, still moving.
  for (int k = 0; k < 10; ++k) {
    const double t = k * kCycle;
    ASSERT_TRUE(Push(100 + k, 0.8 * t * t, -0.5 * 0.8 * t * t).ok()) << k;
  }
  ASSERT_TRUE(controller_->CloseStream(token_).ok());
  for (int k = 0; k < 10; ++k) {
    const CycleFeedback f = Cycle();
    EXPECT_EQ(f.stream_sequence, 100 + k);
    EXPECT_EQ(f.state, MachineState::kStream);
  }
  const std::vector<Eigen::VectorXd> streamed = SentJoints();
  ASSERT_EQ(streamed.size(), 10u);
  for (int k = 0; k < 10; ++k) {
    const double t = k * kCycle;
    EXPECT_NEAR(streamed[static_cast<size_t>(k)][0], 0.8 * t * t, 1e-15);
    EXPECT_NEAR(streamed[static_cast<size_t>(k)][1], -0.4 * t * t, 1e-15);
  }
  // Ended at 0.36 rad/s: braked to rest within the acceleration limit, then idle.
  CyclesUntil(MachineState::kIdle);
  const std::vector<Eigen::VectorXd> q = SentJoints();
  EXPECT_GT(q.size(), 10u);
  EXPECT_LE(MaxRelativeAcceleration(q), 1 + 1e-6);
  EXPECT_NEAR(q.back()[1] / q.back()[0], -0.5, 1e-9);
  const MachineStats stats = controller_->stats();
  EXPECT_EQ(stats.stream_setpoints_received, 10);
  EXPECT_EQ(stats.stream_setpoints_played, 10);
  EXPECT_EQ(stats.late_setpoints, 0);
  EXPECT_EQ(stats.stream_stall_cycles, 0);
  // Latency: 3 ms in transport; setpoint k waited k cycles in the queue.
  const std::vector<SetpointLatency> latencies = recorder_.Latencies();
  ASSERT_EQ(latencies.size(), 10u);
  for (int k = 0; k < 10; ++k) {
    EXPECT_EQ(latencies[static_cast<size_t>(k)].sequence, 100 + k);
    EXPECT_EQ(latencies[static_cast<size_t>(k)].transport, Nanos(milliseconds(3)));
    EXPECT_EQ(latencies[static_cast<size_t>(k)].queueing, Nanos(milliseconds(25 * k)));
  }
}

TEST_F(MotionControllerTest, StreamRefusesBadSetpoints) {
  absl::Status s = Push(1, 0, 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("no setpoint stream is open"));
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  s = Push(5, 0.3, 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s.message(),
            "joint 'a1': stream starts at 0.3 but the measured position is 0 (start tolerance "
            "0.005)");
  ASSERT_TRUE(Push(5, 0, 0).ok());
  s = Push(5, 0, 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "setpoint sequence 5 is a duplicate");
  s = Push(4, 0, 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "setpoint sequence 4 is not after 5");
  const double three[3] = {0, 0, 0};
  absl::StatusOr<PushOutcome> r = controller_->PushSetpoint(token_, 6, three, clock_.Now());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(r.status().message(), "setpoint 6 has 3 joints, expected 2");
  s = Push(6, 0, std::nan(""));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "setpoint 6: joint 'a2' position nan is not finite");
  s = Push(6, 2.5, 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "setpoint 6: joint 'a1' position 2.5 outside [-2, 2]");
  s = Push(6, 0.1, 0);  // 4 rad/s after the first setpoint
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("setpoint 6: joint 'a1' velocity 4 exceeds limit 1"));
  EXPECT_EQ(controller_->status().stream_queue, 1);
  EXPECT_TRUE(Push(6, 0.0001, 0).ok());
  EXPECT_THAT(controller_->Pause(token_).message(),
              HasSubstr("no trajectory is playing (machine box is STREAM; a stream is paced by "
                        "its client)"));
}

TEST_F(MotionControllerTest, StreamQueueIsBounded) {
  MachineConfig c = DefaultConfig();
  c.max_stream_queue = 3;
  Make(c);
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(Push(k, 0, 0).ok());
  const absl::Status s = Push(3, 0, 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(s.message(), "setpoint 3: the stream queue is full (3 setpoints)");
  Cycle();
  EXPECT_TRUE(Push(3, 0, 0).ok());
}

TEST_F(MotionControllerTest, LateSetpointsAreCountedNotPlayed) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  ASSERT_TRUE(Push(1, 0, 0).ok());
  EXPECT_EQ(Cycle().stream_sequence, 1);
  const CycleFeedback stall = Cycle();  // slot 2: nothing there
  EXPECT_FALSE(stall.setpoint_sent);
  EXPECT_EQ(stall.state, MachineState::kStream);
  EXPECT_EQ(Push(2, 0, 0).code(), absl::StatusCode::kDeadlineExceeded);  // kLate
  ASSERT_TRUE(Push(3, 0.0001, 0).ok());
  const CycleFeedback f = Cycle();
  EXPECT_EQ(f.stream_sequence, 3);
  EXPECT_EQ(drives_->sent_count(), 2u);
  const MachineStats stats = controller_->stats();
  EXPECT_EQ(stats.late_setpoints, 1);
  EXPECT_EQ(stats.stream_setpoints_received, 3);
  EXPECT_EQ(stats.stream_setpoints_played, 2);
  EXPECT_EQ(stats.stream_stall_cycles, 1);
  // Sequence 3 is the last received now: a repeat is a duplicate.
  EXPECT_EQ(Push(3, 0, 0).code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(MotionControllerTest, StallWatchdogTripsAfterStallCyclesPlusOne) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  ASSERT_TRUE(Push(1, 0, 0).ok());
  EXPECT_TRUE(Cycle().setpoint_sent);
  for (int k = 1; k <= 4; ++k) {
    const CycleFeedback f = Cycle();
    EXPECT_EQ(f.state, MachineState::kStream) << "stall " << k;
  }
  EXPECT_EQ(drives_->halts(), 0);
  const CycleFeedback f = Cycle();  // the 5th stalled cycle
  EXPECT_EQ(f.state, MachineState::kFault);
  EXPECT_EQ(f.fault_reason, kStallReason);
  EXPECT_EQ(drives_->halts(), 1);
  EXPECT_EQ(controller_->stats().watchdog_trips, 1);
  EXPECT_EQ(controller_->stats().faults, 1);
  const auto changes = recorder_.Changes();
  ASSERT_EQ(changes.size(), 2u);
  EXPECT_EQ(std::get<0>(changes[1]), MachineState::kStream);
  EXPECT_EQ(std::get<1>(changes[1]), MachineState::kFault);
  EXPECT_EQ(std::get<2>(changes[1]), kStallReason);
  // Motion refused until Reset.
  absl::Status s = Push(2, 0, 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("FAULT: setpoint stream stalled for 5 cycles"));
  s = controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)));
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s.message(), absl::StrCat("machine box is in FAULT (", kStallReason, "); Reset first"));
  Cycles(3);
  EXPECT_EQ(drives_->sent_count(), 1u);
  EXPECT_EQ(drives_->halts(), 1);  // halted once
  ASSERT_TRUE(controller_->Reset(token_).ok());
  EXPECT_EQ(Cycle().state, MachineState::kIdle);
  EXPECT_EQ(drives_->resets(), 1);
  EXPECT_TRUE(controller_->OpenStream(token_).ok());
}

TEST_F(MotionControllerTest, DisconnectMidStreamHalts) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  ASSERT_TRUE(Push(1, 0, 0).ok());
  ASSERT_TRUE(Push(2, 0.0001, 0).ok());
  Cycle();
  ASSERT_TRUE(controller_->CancelStream(token_).ok());
  EXPECT_EQ(controller_->status().state, MachineState::kFault);
  EXPECT_EQ(controller_->status().fault_reason,
            "setpoint stream of 'test' cancelled mid-stream (client disconnected)");
  EXPECT_EQ(Cycle().state, MachineState::kFault);
  EXPECT_EQ(drives_->halts(), 1);
  EXPECT_EQ(drives_->sent_count(), 1u);  // setpoint 2 was never sent
  EXPECT_EQ(controller_->stats().watchdog_trips, 1);
}

TEST_F(MotionControllerTest, DisconnectBeforeTheStreamStartedJustEndsIt) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  ASSERT_TRUE(Push(1, 0, 0).ok());
  ASSERT_TRUE(controller_->CancelStream(token_).ok());
  EXPECT_EQ(Cycle().state, MachineState::kIdle);
  EXPECT_EQ(drives_->halts(), 0);
  EXPECT_EQ(drives_->sent_count(), 0u);
}

// A stream along the joint-space line q = s * (1, -0.5): s accelerates at 1 (half of a1's limit)
// to 0.3 and cruises; path_s(k) is s at slot k.
double PathS(int k) {
  const double t = k * kCycle;
  const double t_ramp = 0.3;  // 12 cycles
  if (t <= t_ramp) return 0.5 * t * t;
  return 0.5 * t_ramp * t_ramp + 0.3 * (t - t_ramp);
}

TEST_F(MotionControllerTest, AMissedSlotWhileMovingIsBridgedByBrakingAndTheStreamContinues) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  for (int k = 0; k <= 15; ++k) ASSERT_TRUE(Push(k, PathS(k), -0.5 * PathS(k)).ok()) << k;
  Cycles(16);  // slots 0..15 played, cruising at s' = 0.3
  // Slot 16's setpoint has not arrived: the arm brakes along its line instead of standing.
  const CycleFeedback gap = Cycle();
  EXPECT_EQ(gap.state, MachineState::kStream);
  EXPECT_TRUE(gap.setpoint_sent);
  EXPECT_EQ(gap.stream_sequence, -1);
  EXPECT_EQ(Push(16, PathS(16), -0.5 * PathS(16)).code(),
            absl::StatusCode::kDeadlineExceeded);  // kLate
  // BrakeStep: a1 (the binding joint, 2 rad/s^2) loses 0.05 rad/s, so s' = 0.25.
  const std::vector<double> braked = controller_->status().setpoint;
  const double s_braked = braked[0];
  EXPECT_NEAR(s_braked, PathS(15) + 0.25 * kCycle, 1e-12);
  EXPECT_NEAR(braked[1], -0.5 * s_braked, 1e-12);
  // The original path is out of reach from there (it would need 4 rad/s^2 on a1)...
  absl::Status s = Push(17, PathS(17), -0.5 * PathS(17));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("setpoint 17: joint 'a1' acceleration 4"));
  // ...and the refusal says why: the gap was braked through, the path must be re-planned.
  EXPECT_THAT(s.message(), HasSubstr("after 1 missing setpoints the arm was braked: re-plan from "
                                     "the braked state, the original path would need more than "
                                     "the acceleration limit"));
  // ...so the client re-plans from the braked state: back up to 0.3 at 1 rad/s^2, cruise, close.
  double s_now = s_braked;
  double speed = 0.25;
  for (int k = 17; k <= 24; ++k) {
    speed = std::min(0.3, speed + 1.0 * kCycle);
    s_now += speed * kCycle;
    ASSERT_TRUE(Push(k, s_now, -0.5 * s_now).ok()) << k;
  }
  ASSERT_TRUE(controller_->CloseStream(token_).ok());
  for (int k = 17; k <= 24; ++k) {
    const CycleFeedback f = Cycle();
    EXPECT_EQ(f.state, MachineState::kStream) << k;
    EXPECT_EQ(f.stream_sequence, k);
  }
  CyclesUntil(MachineState::kIdle);
  // Every slot of the motion got a setpoint, one cycle apart, all on the line, and the whole
  // commanded sequence (from rest to rest, the bridged slot included) is within the limits.
  const std::vector<FakeDriveGroup::Sent> sent = drives_->sent();
  for (size_t k = 1; k < sent.size(); ++k) {
    EXPECT_EQ(sent[k].time - sent[k - 1].time, Nanos(milliseconds(25))) << k;
  }
  const std::vector<Eigen::VectorXd> q = SentJoints();
  ASSERT_GT(q.size(), 26u);
  for (const Eigen::VectorXd& p : q) EXPECT_NEAR(p[1], -0.5 * p[0], 1e-12);
  EXPECT_NEAR(q[16][0], s_braked, 1e-12);
  EXPECT_LE(MaxRelativeAcceleration(q), 1 + 1e-6);
  const MachineStats stats = controller_->stats();
  EXPECT_EQ(stats.faults, 0);
  EXPECT_EQ(stats.safety_violations, 0);
  EXPECT_EQ(stats.stream_stall_cycles, 1);
  EXPECT_EQ(stats.late_setpoints, 1);
  EXPECT_EQ(stats.stream_setpoints_played, 24);
  EXPECT_EQ(drives_->halts(), 0);
}

TEST_F(MotionControllerTest, AGapLongerThanStallCyclesWhileMovingStillTripsTheWatchdog) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  for (int k = 0; k <= 15; ++k) ASSERT_TRUE(Push(k, PathS(k), -0.5 * PathS(k)).ok()) << k;
  Cycles(16);
  // stall_cycles = 4: four bridged (braking) cycles, then the watchdog, as for a stream at rest.
  for (int k = 1; k <= 4; ++k) {
    const CycleFeedback f = Cycle();
    EXPECT_EQ(f.state, MachineState::kStream) << "stall " << k;
    EXPECT_TRUE(f.setpoint_sent) << "stall " << k;
  }
  EXPECT_EQ(drives_->halts(), 0);
  EXPECT_EQ(drives_->sent_count(), 20u);
  const CycleFeedback f = Cycle();  // the 5th stalled cycle
  EXPECT_EQ(f.state, MachineState::kFault);
  EXPECT_EQ(f.fault_reason, kStallReason);
  EXPECT_FALSE(f.setpoint_sent);
  EXPECT_EQ(drives_->halts(), 1);
  EXPECT_EQ(drives_->halt_at_sent().back(), 20u);
  const MachineStats stats = controller_->stats();
  EXPECT_EQ(stats.watchdog_trips, 1);
  EXPECT_EQ(stats.faults, 1);
  EXPECT_EQ(stats.safety_violations, 0);
  EXPECT_EQ(stats.stream_stall_cycles, 5);
  // The bridged cycles braked within the limits (still moving when halted: s' = 0.3 - 4 * 0.05).
  const std::vector<Eigen::VectorXd> q = SentJoints();
  const double last_speed = (q[19][0] - q[18][0]) / kCycle;
  EXPECT_NEAR(last_speed, 0.1, 1e-9);
  EXPECT_LE(MaxRelativeAccelerationFromRest(q), 1 + 1e-6);
  const auto changes = recorder_.Changes();
  ASSERT_EQ(changes.size(), 2u);
  EXPECT_EQ(std::get<1>(changes[1]), MachineState::kFault);
  EXPECT_EQ(std::get<2>(changes[1]), kStallReason);
}

TEST_F(MotionControllerTest, AnUnreachableSetpointQueuedAcrossAGapIsASafetyFault) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  auto a1 = [](int k) { return 0.8 * (k * kCycle) * (k * kCycle); };  // 1.6 rad/s^2
  for (int k = 0; k <= 5; ++k) ASSERT_TRUE(Push(k, a1(k), 0).ok()) << k;
  // Setpoint 6 never comes; 7 is queued before its predecessor's slot is known to be missing, so
  // only the cycle can check it: against the state braked through slot 6 (0.18 -> 0.13 rad/s).
  ASSERT_TRUE(Push(7, a1(7), 0).ok());
  Cycles(6);
  const CycleFeedback gap = Cycle();
  EXPECT_TRUE(gap.setpoint_sent);
  EXPECT_EQ(gap.state, MachineState::kStream);
  const CycleFeedback f = Cycle();
  EXPECT_EQ(f.state, MachineState::kFault);
  EXPECT_THAT(f.fault_reason,
              ::testing::MatchesRegex(
                  "safety check refused the stream setpoint 7 \\(after 1 missing setpoints the "
                  "arm was braked: the client must re-plan from the braked state, its original "
                  "path needs more than the limits\\): joint 'a1' acceleration 8\\.8[0-9]* "
                  "exceeds limit 2 \\(velocity 0\\.1(3|29999)[0-9]* -> 0\\.(35|349999)[0-9]*\\)"));
  EXPECT_EQ(drives_->sent_count(), 7u);  // 0..5 and the bridged slot 6
  EXPECT_EQ(drives_->halts(), 1);
  EXPECT_EQ(controller_->stats().safety_violations, 1);
}

TEST_F(MotionControllerTest, AnUnreachableSetpointAfterAGapIsRefusedAndTheStreamGoesOn) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  auto a1 = [](int k) { return 0.8 * (k * kCycle) * (k * kCycle); };
  for (int k = 0; k <= 5; ++k) ASSERT_TRUE(Push(k, a1(k), 0).ok()) << k;
  Cycles(7);  // 0..5 played, 6 bridged
  // Far beyond reach of the braked state (0.13 rad/s): refused to the client, nothing faults.
  absl::Status s = Push(7, a1(7) + 0.02, 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("setpoint 7: joint 'a1' velocity 1.1"));
  EXPECT_THAT(s.message(), HasSubstr("exceeds limit 1"));
  s = Push(7, a1(7), 0);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()),
              ::testing::MatchesRegex(
                  "setpoint 7: joint 'a1' acceleration 8\\.8[0-9]* exceeds limit 2 \\(velocity "
                  "0\\.1(3|29999)[0-9]* -> 0\\.(35|349999)[0-9]*\\) \\(after 1 missing "
                  "setpoints the arm was braked: re-plan from the braked state, the original path "
                  "would need more than the acceleration limit\\)"));
  EXPECT_EQ(controller_->status().state, MachineState::kStream);
  // A setpoint within reach (holding 0.13 rad/s) is accepted and played in its slot.
  const double q6 = controller_->status().setpoint[0];
  ASSERT_TRUE(Push(7, q6 + 0.13 * kCycle, 0).ok());
  const CycleFeedback f = Cycle();
  EXPECT_EQ(f.state, MachineState::kStream);
  EXPECT_EQ(f.stream_sequence, 7);
  EXPECT_EQ(controller_->stats().faults, 0);
  EXPECT_LE(MaxRelativeAccelerationFromRest(SentJoints()), 1 + 1e-6);
}

TEST_F(MotionControllerTest, StopBrakesAStream) {
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  auto p = [](int k) { return 0.8 * (k * kCycle) * (k * kCycle); };
  for (int k = 0; k < 12; ++k) ASSERT_TRUE(Push(k, p(k), 0.5 * p(k)).ok());
  Cycles(8);
  ASSERT_TRUE(controller_->Stop().ok());
  CyclesUntil(MachineState::kIdle);
  const std::vector<Eigen::VectorXd> q = SentJoints();
  EXPECT_GT(q.size(), 8u);
  EXPECT_LT(q.back()[0], p(11));
  EXPECT_LE(MaxRelativeAcceleration(q), 1 + 1e-6);
  EXPECT_EQ(drives_->halts(), 0);
  EXPECT_EQ(Push(12, 0, 0).code(), absl::StatusCode::kFailedPrecondition);
}

// --- Control ----------------------------------------------------------------------------------

TEST_F(MotionControllerTest, SecondClientIsRefused) {
  absl::StatusOr<LeaseToken> other = controller_->AcquireControl("planner");
  EXPECT_EQ(other.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(other.status().message(), "machine box is controlled by 'test'");
  const LeaseToken forged{token_.id + 100, "planner"};
  const interpolation::Trajectory t = Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0));
  absl::Status s = controller_->ExecuteTrajectory(forged, t);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s.message(), "machine box is controlled by 'test'");
  EXPECT_EQ(controller_->OpenStream(forged).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(controller_->SetSpeedOverride(forged, 10).code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(controller_->ReleaseControl(forged).code(), absl::StatusCode::kFailedPrecondition);
  Cycles(3);
  EXPECT_EQ(drives_->sent_count(), 0u);
  ASSERT_TRUE(controller_->ReleaseControl(token_).ok());
  other = controller_->AcquireControl("planner");
  ASSERT_TRUE(other.ok());
  EXPECT_EQ(controller_->status().controlled_by, "planner");
  EXPECT_EQ(controller_->ExecuteTrajectory(token_, t).code(),
            absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(controller_->ExecuteTrajectory(*other, t).ok());
}

TEST_F(MotionControllerTest, LeaseExpiresOnTheInjectedClock) {
  MachineConfig c = DefaultConfig();
  c.lease_timeout = absl::Seconds(1);
  Make(c);
  clock_.Advance(milliseconds(1500));
  absl::StatusOr<LeaseToken> other = controller_->AcquireControl("planner");
  ASSERT_TRUE(other.ok()) << other.status();
  EXPECT_EQ(controller_->OpenStream(token_).message(), "machine box is controlled by 'planner'");
}

// --- Faults -----------------------------------------------------------------------------------

TEST_F(MotionControllerTest, ModuleFaultHaltsAndNeedsReset) {
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, -1)))
          .ok());
  Cycles(10);
  drives_->SetFault(0, "position limit");
  drives_->SetStickyFault(true);
  const CycleFeedback f = Cycle();
  EXPECT_EQ(f.state, MachineState::kFault);
  EXPECT_EQ(f.fault_reason, "module 11 (joint 'a2') reports a fault: position limit");
  EXPECT_EQ(drives_->halts(), 1);
  EXPECT_EQ(drives_->halt_at_sent(), (std::vector<size_t>{11}));  // right after the 11th step
  Cycles(5);
  EXPECT_EQ(drives_->sent_count(), 11u);
  EXPECT_EQ(drives_->watchdogs(), 16);  // refreshed in FAULT too
  const Eigen::Vector2d here(controller_->status().measured[0], controller_->status().measured[1]);
  absl::Status s = controller_->ExecuteTrajectory(token_, Ptp(here, Eigen::Vector2d(0, 0)));
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("machine box is in FAULT (module 11 (joint 'a2') reports"));

  // The module keeps its fault through the first reset.
  ASSERT_TRUE(controller_->Reset(token_).ok());
  EXPECT_EQ(Cycle().state, MachineState::kFault);
  EXPECT_EQ(drives_->resets(), 1);
  EXPECT_EQ(controller_->status().fault_reason,
            "reset: module 11 (joint 'a2') still reports a fault: position limit");
  drives_->SetStickyFault(false);
  ASSERT_TRUE(controller_->Reset(token_).ok());
  EXPECT_EQ(Cycle().state, MachineState::kIdle);
  EXPECT_EQ(drives_->resets(), 2);
  s = controller_->Reset(token_);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(s.message(), "nothing to reset: machine box is IDLE");
  ASSERT_TRUE(controller_->ExecuteTrajectory(token_, Ptp(here, Eigen::Vector2d(0, 0))).ok());
  CyclesUntil(MachineState::kIdle);
  EXPECT_EQ(controller_->status().measured, (std::vector<double>{0.0, 0.0}));
}

TEST_F(MotionControllerTest, FailedResetKeepsTheFault) {
  drives_->SetFault(1, "watchdog timeout");
  Cycle();
  ASSERT_EQ(controller_->status().state, MachineState::kFault);
  drives_->SetResetError(absl::UnavailableError("module 12 still reports a fault"));
  ASSERT_TRUE(controller_->Reset(token_).ok());
  Cycle();
  EXPECT_EQ(controller_->status().state, MachineState::kFault);
  EXPECT_EQ(controller_->status().fault_reason, "reset failed: module 12 still reports a fault");
  EXPECT_EQ(controller_->stats().reset_errors, 1);
}

TEST_F(MotionControllerTest, SilentModuleHalts) {
  drives_->SetSilent(1, true);
  EXPECT_EQ(Cycle().state, MachineState::kIdle);
  EXPECT_EQ(Cycle().state, MachineState::kIdle);
  const CycleFeedback f = Cycle();
  EXPECT_EQ(f.state, MachineState::kFault);
  EXPECT_EQ(f.fault_reason, "module 12 (joint 'a1') gave no state answer for 3 cycles");
  EXPECT_EQ(f.answered, (std::vector<bool>{false, true}));
  EXPECT_EQ(drives_->halts(), 1);
}

TEST_F(MotionControllerTest, FollowingErrorHalts) {
  MachineConfig c = DefaultConfig();
  c.max_following_error = 0.01;
  Make(c);
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)))
          .ok());
  drives_->SetFollow(false);  // the arm does not move
  const int cycles = CyclesUntil(MachineState::kFault);
  EXPECT_GT(cycles, 3);
  EXPECT_THAT(controller_->status().fault_reason, HasSubstr("joint 'a1' following error"));
  EXPECT_THAT(controller_->status().fault_reason, HasSubstr("exceeds 0.01"));
  EXPECT_EQ(drives_->halts(), 1);
}

TEST_F(MotionControllerTest, BusErrorsInConsecutiveCyclesHalt) {
  drives_->SetWatchdogError(absl::UnavailableError("bus off"));
  EXPECT_EQ(Cycle().state, MachineState::kIdle);
  EXPECT_EQ(Cycle().state, MachineState::kIdle);
  const CycleFeedback f = Cycle();
  EXPECT_EQ(f.state, MachineState::kFault);
  EXPECT_EQ(f.fault_reason,
            "bus errors in 3 consecutive cycles, the last: RefreshWatchdog: bus off");
  EXPECT_EQ(controller_->stats().watchdog_errors, 3);
  // A single error does not: the streak restarts.
  Make(DefaultConfig());
  drives_->SetCollectError(absl::UnavailableError("rx overrun"));
  Cycles(2);
  drives_->SetCollectError(absl::OkStatus());
  Cycles(5);
  EXPECT_EQ(controller_->status().state, MachineState::kIdle);
  EXPECT_EQ(controller_->stats().state_errors, 2);
}

TEST_F(MotionControllerTest, SendErrorDuringMotionHalts) {
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)))
          .ok());
  Cycles(3);
  drives_->SetSendError(absl::ResourceExhaustedError("tx queue full"));
  const CycleFeedback f = Cycle();
  EXPECT_EQ(f.state, MachineState::kFault);
  EXPECT_EQ(f.fault_reason, "SendSetpoints failed: tx queue full");
  EXPECT_EQ(drives_->halts(), 1);
  EXPECT_EQ(controller_->stats().send_errors, 1);
}

// --- Schedule and threads ---------------------------------------------------------------------

TEST_F(MotionControllerTest, ScheduleCountsAMissedCycleWhenRunCycleOverruns) {
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0)))
          .ok());
  CycleThread schedule(clock_, absl::Milliseconds(25), [&](const CycleTiming& timing) {
    controller_->RecordCycleTiming(timing);
    // The bus is slow in the third cycle: its state answers take 40 ms.
    if (timing.slot == 2) drives_->AdvanceClockInNextCollect(milliseconds(40));
    controller_->RunCycle();
    return true;
  });
  EXPECT_EQ(schedule.RunInCallingThread(6), 6);
  EXPECT_EQ(controller_->stats().missed_cycles, 1);
  EXPECT_EQ(controller_->stats().cycles, 6);
  const std::vector<CycleTiming> timings = recorder_.Timings();
  ASSERT_EQ(timings.size(), 6u);
  EXPECT_EQ(timings[3].slot, 4);
  EXPECT_EQ(timings[3].missed, 1);
  EXPECT_EQ(timings[3].period, Nanos(milliseconds(50)));
  // Playback goes on one setpoint per cycle run: the missed slot delays it.
  EXPECT_EQ(drives_->sent_count(), 6u);
}

TEST_F(MotionControllerTest, ShutdownStopsUnderControlThenHalts) {
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(0, 0), Eigen::Vector2d(1.9, 1)))
          .ok());
  Cycles(40);
  controller_->Shutdown();  // no cycle thread: the test runs the cycles
  EXPECT_EQ(controller_->OpenStream(token_).message(), "machine box is shutting down");
  CyclesUntil(MachineState::kShutdown);
  EXPECT_EQ(drives_->halts(), 1);
  const std::vector<Eigen::VectorXd> q = SentJoints();
  EXPECT_EQ(drives_->halt_at_sent(), (std::vector<size_t>{q.size()}));  // after the last step
  EXPECT_LE(MaxRelativeAcceleration(q), 1 + 1e-6);
  EXPECT_LT(q.back()[0], 1.9 - 0.1);
  const int watchdogs = drives_->watchdogs();
  Cycles(3);  // nothing more
  EXPECT_EQ(drives_->watchdogs(), watchdogs);
  const auto changes = recorder_.Changes();
  ASSERT_FALSE(changes.empty());
  EXPECT_EQ(std::get<1>(changes.back()), MachineState::kShutdown);
}

TEST_F(MotionControllerTest, CycleThreadWithConcurrentCommands) {
  // The cycle thread runs on the fake clock as fast as it can (thousands of cycles between two
  // pushes of this thread), so the stream below must not trip the stall watchdog here.
  MachineConfig c = DefaultConfig();
  c.stall_cycles = 1'000'000'000;
  Make(c);
  ASSERT_TRUE(controller_->Start().ok());
  EXPECT_EQ(controller_->Start().code(), absl::StatusCode::kFailedPrecondition);
  auto wait_idle = [&] {
    while (controller_->status().state != MachineState::kIdle) std::this_thread::yield();
  };
  std::atomic<bool> done{false};
  std::thread watcher([&] {
    while (!done.load()) {
      const MachineStatus s = controller_->status();
      EXPECT_EQ(s.measured.size(), 2u);
      (void)controller_->stats();
      std::this_thread::yield();
    }
  });
  for (int round = 0; round < 3; ++round) {
    const Eigen::Vector2d here(controller_->status().measured[0],
                               controller_->status().measured[1]);
    const Eigen::Vector2d goal =
        round % 2 == 0 ? Eigen::Vector2d(0.5, -0.5) : Eigen::Vector2d(0, 0);
    ASSERT_TRUE(controller_->ExecuteTrajectory(token_, Ptp(here, goal)).ok());
    (void)controller_->Pause(token_);
    (void)controller_->SetSpeedOverride(token_, 70);
    (void)controller_->Resume(token_);
    wait_idle();
  }
  // A stream pushed from this thread while the cycle plays it.
  ASSERT_TRUE(controller_->OpenStream(token_).ok());
  const double q0 = controller_->status().measured[0];
  const double q1 = controller_->status().measured[1];
  for (int k = 0; k < 200; ++k) {
    absl::StatusOr<PushOutcome> r =
        controller_->PushSetpoint(token_, k, std::vector<double>{q0, q1}, clock_.Now());
    ASSERT_TRUE(r.ok()) << r.status();
  }
  ASSERT_TRUE(controller_->CloseStream(token_).ok());
  wait_idle();
  EXPECT_EQ(controller_->stats().stream_setpoints_played,
            200 - controller_->stats().late_setpoints);
  ASSERT_TRUE(
      controller_->ExecuteTrajectory(token_, Ptp(Eigen::Vector2d(q0, q1), Eigen::Vector2d(1.5, 1)))
          .ok());
  controller_->Shutdown();  // stops, halts, and the thread ends
  done = true;
  watcher.join();
  EXPECT_EQ(controller_->status().state, MachineState::kShutdown);
  EXPECT_GE(drives_->halts(), 1);
  EXPECT_EQ(drives_->halt_at_sent().back(), drives_->sent_count());
  EXPECT_EQ(controller_->Start().code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(MotionControllerTest, RemovedObserversAreNotCalled) {
  Recorder other;
  controller_->AddObserver(&other);
  Cycle();
  controller_->RemoveObserver(&other);
  Cycles(2);
  EXPECT_EQ(other.Cycles().size(), 1u);
  EXPECT_EQ(recorder_.Cycles().size(), 3u);
}

}  // namespace
}  // namespace vrc::machine
