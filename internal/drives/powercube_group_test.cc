// PowerCubeGroup against a SimulatedArm on the virtual bus, on a FakeClock.
#include "internal/drives/powercube_group.h"

#include <cmath>
#include <iostream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "internal/drives/powercube_protocol.h"
#include "internal/drives/simulated_powercube.h"

namespace vrc::drives {
namespace {

namespace pc = powercube;
using canbus::CanFrame;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr absl::Duration kCycle = absl::Milliseconds(10);
// Real time a silent module costs a collection; answers of the simulation are there at once.
constexpr absl::Duration kShortTimeout = absl::Milliseconds(20);

class PowerCubeGroupTest : public ::testing::Test {
 protected:
  void SetUp() override { host_ = bus_.Attach(); }

  // Modules 1..n: [-2, 2] rad, 1 rad/s, `acc` rad/s^2.
  void MakeArm(int n, double acc = 1000, bool sync = false) {
    SimulatedPowerCubeConfig c;
    c.limits = {-2.0, 2.0, 1.0, acc};
    c.sync_motion = sync;
    absl::StatusOr<std::unique_ptr<SimulatedArm>> arm = SimulatedArm::Create(bus_, clock_, n, c);
    ASSERT_TRUE(arm.ok()) << arm.status();
    arm_ = *std::move(arm);
  }

  void MakeGroup(std::vector<int> ids, bool synchronised = true) {
    PowerCubeGroupOptions o;
    o.module_ids = std::move(ids);
    o.synchronised_motion = synchronised;
    o.answer_timeout = kShortTimeout;
    absl::StatusOr<std::unique_ptr<PowerCubeGroup>> g =
        PowerCubeGroup::Create(*host_, clock_, std::move(o));
    ASSERT_TRUE(g.ok()) << g.status();
    group_ = *std::move(g);
  }

  std::vector<ModuleState> Collect() {
    EXPECT_TRUE(group_->RequestState().ok());
    absl::StatusOr<std::vector<ModuleState>> s = group_->CollectState(kShortTimeout);
    EXPECT_TRUE(s.ok()) << s.status();
    return s.ok() ? *s : std::vector<ModuleState>{};
  }

  FakeClock clock_;
  canbus::VirtualBus bus_;
  std::unique_ptr<canbus::CanBus> host_;
  std::unique_ptr<SimulatedArm> arm_;
  std::unique_ptr<PowerCubeGroup> group_;
};

TEST_F(PowerCubeGroupTest, CreateValidatesTheOptions) {
  PowerCubeGroupOptions o;
  absl::StatusOr<std::unique_ptr<PowerCubeGroup>> g = PowerCubeGroup::Create(*host_, clock_, o);
  EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(g.status().message(), HasSubstr("at least one module id"));
  o.module_ids = {1, 40};
  g = PowerCubeGroup::Create(*host_, clock_, o);
  EXPECT_EQ(g.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(g.status().message(), HasSubstr("module id 40 is outside 1..31"));
  o.module_ids = {1, 2, 1};
  g = PowerCubeGroup::Create(*host_, clock_, o);
  EXPECT_THAT(g.status().message(), HasSubstr("module id 1 appears twice"));
  o.module_ids = {1};
  o.poll_interval = absl::ZeroDuration();
  g = PowerCubeGroup::Create(*host_, clock_, o);
  EXPECT_THAT(g.status().message(), HasSubstr("poll interval must be > 0, got 0"));
}

TEST_F(PowerCubeGroupTest, DiscoverReadsEveryModulesLimitsAndSetsSyncMotion) {
  std::vector<SimulatedPowerCubeConfig> configs(3);
  configs[0].id = 1;
  configs[0].limits = {-1.5, 1.5, 0.75, 4.0};
  configs[1].id = 2;
  configs[1].limits = {-2.25, 0.5, 1.25, 8.0};
  configs[2].id = 4;
  configs[2].limits = {-3.0, 3.0, 2.0, 16.0};
  absl::StatusOr<std::unique_ptr<SimulatedArm>> arm = SimulatedArm::Create(bus_, clock_, configs);
  ASSERT_TRUE(arm.ok()) << arm.status();
  arm_ = *std::move(arm);
  MakeGroup({4, 1, 2});  // module order is the group's, not the bus's
  EXPECT_TRUE(group_->synchronised_motion());

  absl::StatusOr<std::vector<ModuleLimits>> limits = group_->Discover(kShortTimeout);
  ASSERT_TRUE(limits.ok()) << limits.status();
  ASSERT_EQ(limits->size(), 3u);
  const ModuleLimits& m4 = (*limits)[0];
  EXPECT_EQ(m4.min_position, -3.0);
  EXPECT_EQ(m4.max_position, 3.0);
  EXPECT_EQ(m4.max_velocity, 2.0);
  EXPECT_EQ(m4.max_acceleration, 16.0);
  EXPECT_EQ((*limits)[1].max_velocity, 0.75);
  EXPECT_EQ((*limits)[2].min_position, -2.25);
  EXPECT_EQ((*limits)[2].max_position, 0.5);
  EXPECT_EQ((*limits)[2].max_acceleration, 8.0);
  for (int id : {1, 2, 4}) EXPECT_TRUE(arm_->module(id).sync_motion()) << id;
}

TEST_F(PowerCubeGroupTest, DiscoverClearsSyncMotionForAStepOnReceiptGroup) {
  MakeArm(2, 1000, /*sync=*/true);
  MakeGroup({1, 2}, /*synchronised=*/false);
  ASSERT_TRUE(group_->Discover(kShortTimeout).ok());
  EXPECT_FALSE(arm_->module(1).sync_motion());
  EXPECT_FALSE(arm_->module(2).sync_motion());
}

TEST_F(PowerCubeGroupTest, DiscoverNamesTheModulesThatStaySilent) {
  MakeArm(3);
  MakeGroup({1, 2, 3, 5, 6});
  absl::StatusOr<std::vector<ModuleLimits>> limits = group_->Discover(kShortTimeout);
  EXPECT_EQ(limits.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(limits.status().message(),
              HasSubstr("PowerCube modules 5, 6 on bus 'virtual' did not answer"));
  EXPECT_THAT(limits.status().message(), HasSubstr("within 20ms"));
}

TEST_F(PowerCubeGroupTest, SetpointsAreTrackedAndCollectStateReportsThem) {
  MakeArm(3, /*acc=*/20);
  MakeGroup({1, 2, 3});
  ASSERT_TRUE(group_->Discover(kShortTimeout).ok());
  // A 2 s cosine move per joint (peak velocity 0.79 rad/s, acceleration 1.2 rad/s^2).
  const std::vector<double> amplitude = {1.0, -0.5, 0.25};
  auto target = [&](int joint, double t) {
    return amplitude[joint] * 0.5 * (1 - std::cos(M_PI * std::min(t, 2.0) / 2.0));
  };
  double worst = 0;
  for (int k = 0; k < 250; ++k) {
    const double t_next = (k + 1) * 0.01;
    std::vector<double> p = {target(0, t_next), target(1, t_next), target(2, t_next)};
    ASSERT_TRUE(group_->SendSetpoints(p, kCycle).ok());
    ASSERT_TRUE(group_->RefreshWatchdog().ok());
    clock_.Advance(std::chrono::milliseconds(10));
    const std::vector<ModuleState> s = Collect();
    ASSERT_EQ(s.size(), 3u);
    for (int j = 0; j < 3; ++j) {
      ASSERT_TRUE(s[j].answered) << "cycle " << k << " module " << s[j].id;
      ASSERT_FALSE(s[j].fault) << s[j].fault_reason;
      worst = std::max(worst, std::abs(s[j].position - p[j]));
    }
  }
  // Each step is reached in its cycle (to the float32 of the wire).
  EXPECT_LT(worst, 1e-5);
  const std::vector<ModuleState> s = Collect();
  EXPECT_EQ(s[0].id, 1);
  EXPECT_NEAR(s[0].position, 1.0, 1e-6);
  EXPECT_NEAR(s[1].position, -0.5, 1e-6);
  EXPECT_NEAR(s[2].position, 0.25, 1e-6);
  EXPECT_FALSE(s[0].moving);
}

// Frames take time on a real bus: this listener (attached before the modules, so called first)
// moves the fake clock by `per_frame` for every frame sent, as the bus would.
class BusTimeTest : public PowerCubeGroupTest {
 protected:
  void SetUp() override {
    PowerCubeGroupTest::SetUp();
    listener_ = bus_.AddListener([this](const canbus::TimedFrame&) { clock_.Advance(per_frame_); });
  }
  void TearDown() override { bus_.RemoveListener(listener_); }

  // Sends one 5 mm step to each of 3 modules and returns how far each got when the last
  // module's step (or the synchronised start) was 5 ms ago.
  std::vector<double> FractionsAfterStep(bool synchronised) {
    MakeArm(3, /*acc=*/1000, /*sync=*/synchronised);
    MakeGroup({1, 2, 3}, synchronised);
    EXPECT_TRUE(group_->SendSetpoints({0.005, 0.005, 0.005}, kCycle).ok());
    clock_.Advance(std::chrono::milliseconds(5));
    std::vector<double> f;
    for (double p : arm_->positions()) f.push_back(p / 0.005);
    return f;
  }

  const Nanos per_frame_ = std::chrono::milliseconds(1);  // exaggerated: ~0.14 ms at 1 Mbit/s
  int listener_ = 0;
};

TEST_F(BusTimeTest, SynchronisedStepsStartTogether) {
  // The three steps and STARTMOVE take 4 ms of bus; the modules start together on STARTMOVE.
  const std::vector<double> f = FractionsAfterStep(/*synchronised=*/true);
  EXPECT_NEAR(f[0], 0.5, 1e-6);
  EXPECT_NEAR(f[1], 0.5, 1e-6);
  EXPECT_NEAR(f[2], 0.5, 1e-6);
}

TEST_F(BusTimeTest, StepOnReceiptStartsEachModuleWhenItsFrameArrives) {
  // Module 1 got its step 2 ms before module 3: 2 ms of a 10 ms step ahead.
  const std::vector<double> f = FractionsAfterStep(/*synchronised=*/false);
  EXPECT_NEAR(f[0], 0.7, 1e-6);
  EXPECT_NEAR(f[1], 0.6, 1e-6);
  EXPECT_NEAR(f[2], 0.5, 1e-6);
}

TEST_F(PowerCubeGroupTest, ModulesLeftInSyncModeWaitForAStartThatNeverComes) {
  // Why Discover sets the config bit: a step-on-receipt group sends no STARTMOVE.
  MakeArm(2, 1000, /*sync=*/true);
  MakeGroup({1, 2}, /*synchronised=*/false);
  ASSERT_TRUE(group_->SendSetpoints({0.005, 0.005}, kCycle).ok());
  clock_.Advance(std::chrono::milliseconds(20));
  EXPECT_THAT(arm_->positions(), ElementsAre(0.0, 0.0));
  ASSERT_TRUE(group_->Discover(kShortTimeout).ok());
  ASSERT_TRUE(group_->SendSetpoints({0.005, 0.005}, kCycle).ok());
  clock_.Advance(std::chrono::milliseconds(20));
  EXPECT_NEAR(arm_->position(1), 0.005, 1e-6);
  EXPECT_NEAR(arm_->position(2), 0.005, 1e-6);
}

TEST_F(PowerCubeGroupTest, ACycleIsThreeNPlusTwoFramesOutAndThreeNIn) {
  MakeArm(6);
  MakeGroup({1, 2, 3, 4, 5, 6});
  ASSERT_TRUE(group_->Discover(kShortTimeout).ok());
  std::unique_ptr<canbus::CanBus> sniffer = bus_.Attach();
  ASSERT_TRUE(group_->SendSetpoints({0, 0, 0, 0, 0, 0}, kCycle).ok());
  ASSERT_TRUE(group_->RefreshWatchdog().ok());
  const std::vector<ModuleState> s = Collect();
  int out = 0, in = 0;
  double bus_ms = 0;
  for (;;) {
    absl::StatusOr<canbus::TimedFrame> f = sniffer->Receive(absl::ZeroDuration());
    if (!f.ok()) break;
    (f->frame.id >= pc::kAckBase && f->frame.id <= pc::kAckBase + 31 ? in : out)++;
    bus_ms += absl::ToDoubleMilliseconds(canbus::FrameTime(f->frame, 1e6));
  }
  EXPECT_EQ(out, 3 * 6 + 2);
  EXPECT_EQ(in, 3 * 6);
  EXPECT_EQ(out + in, PowerCubeCycleFrames(6));  // what the box's bus budget counts
  std::cout << "one cycle of 6 modules: " << out << " frames out, " << in << " in, " << bus_ms
            << " ms of a 1 Mbit/s bus\n";
  // The group skipped the six step acks.
  EXPECT_EQ(group_->frames_skipped(), 6u);
}

TEST_F(PowerCubeGroupTest, CollectStateMarksASilentModuleAndKeepsItsLastState) {
  MakeArm(3);
  MakeGroup({1, 2, 3});
  ASSERT_TRUE(group_->SendSetpoints({0.005, 0.005, 0.005}, kCycle).ok());
  clock_.Advance(std::chrono::milliseconds(10));
  std::vector<ModuleState> s = Collect();
  ASSERT_TRUE(s[1].answered);
  EXPECT_NEAR(s[1].position, 0.005, 1e-6);
  arm_->module(2).SetConnected(false);
  ASSERT_TRUE(group_->SendSetpoints({0.01, 0.01, 0.01}, kCycle).ok());
  clock_.Advance(std::chrono::milliseconds(10));
  s = Collect();
  EXPECT_TRUE(s[0].answered);
  EXPECT_FALSE(s[1].answered);
  EXPECT_TRUE(s[2].answered);
  EXPECT_NEAR(s[0].position, 0.01, 1e-6);
  EXPECT_NEAR(s[1].position, 0.005, 1e-6);  // the last known
  EXPECT_EQ(s[1].id, 2);
}

TEST_F(PowerCubeGroupTest, HaltStopsEveryModuleUntilReset) {
  MakeArm(3);
  MakeGroup({1, 2, 3});
  ASSERT_TRUE(group_->Discover(kShortTimeout).ok());
  ASSERT_TRUE(group_->SendSetpoints({0.1, 0.1, 0.1}, absl::Milliseconds(200)).ok());
  clock_.Advance(std::chrono::milliseconds(100));
  ASSERT_TRUE(group_->Halt().ok());
  clock_.Advance(std::chrono::milliseconds(100));
  std::vector<ModuleState> s = Collect();
  for (const ModuleState& m : s) {
    EXPECT_TRUE(m.halted) << m.id;
    EXPECT_FALSE(m.fault) << m.id;
    EXPECT_FALSE(m.moving) << m.id;
    EXPECT_NEAR(m.position, 0.05, 1e-6) << m.id;
  }
  ASSERT_TRUE(group_->SendSetpoints({0.06, 0.06, 0.06}, kCycle).ok());
  clock_.Advance(std::chrono::milliseconds(20));
  EXPECT_NEAR(arm_->position(1), 0.05, 1e-6);  // ignored while halted
  ASSERT_TRUE(group_->Reset(absl::Seconds(1)).ok());
  ASSERT_TRUE(group_->SendSetpoints({0.06, 0.06, 0.06}, kCycle).ok());
  clock_.Advance(std::chrono::milliseconds(20));
  EXPECT_NEAR(arm_->position(1), 0.06, 1e-6);
}

TEST_F(PowerCubeGroupTest, WatchdogRefreshKeepsModulesAliveAndResetClearsATrip) {
  MakeArm(2);
  MakeGroup({1, 2});
  for (int k = 0; k < 100; ++k) {
    ASSERT_TRUE(group_->RefreshWatchdog().ok());
    clock_.Advance(std::chrono::milliseconds(50));
  }
  std::vector<ModuleState> s = Collect();
  EXPECT_FALSE(s[0].fault);
  EXPECT_FALSE(s[1].fault);
  clock_.Advance(std::chrono::milliseconds(100));  // 150 ms without a refresh
  s = Collect();
  EXPECT_TRUE(s[0].fault);
  EXPECT_TRUE(s[0].halted);
  EXPECT_EQ(s[0].fault_reason, "watchdog timeout");
  EXPECT_EQ(s[1].fault_reason, "watchdog timeout");
  ASSERT_TRUE(group_->Reset(absl::Milliseconds(50)).ok());
  s = Collect();
  EXPECT_FALSE(s[0].fault);
  EXPECT_EQ(s[0].fault_reason, "");
}

TEST_F(PowerCubeGroupTest, ResetNamesModulesThatDoNotAnswer) {
  MakeArm(3);
  MakeGroup({1, 2, 3});
  arm_->module(3).SetConnected(false);
  const absl::Status s = group_->Reset(absl::Milliseconds(30));
  EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(s.message(), HasSubstr("after RESET and 30ms: not answering: 3"));
}

TEST_F(PowerCubeGroupTest, HomeWaitsUntilEveryModuleIsHomed) {
  std::vector<SimulatedPowerCubeConfig> configs(3);
  for (int i = 0; i < 3; ++i) {
    configs[i].id = i + 1;
    configs[i].limits = {-2.0, 2.0, 1.0, 4.0};
    configs[i].initial_position = 0.5 * (i + 1) * (i == 1 ? -1 : 1);  // 0.5, -1, 1.5
  }
  arm_ = *SimulatedArm::Create(bus_, clock_, configs);
  MakeGroup({1, 2, 3});
  ASSERT_TRUE(group_->Home(absl::Seconds(10)).ok());
  for (int id : {1, 2, 3}) {
    EXPECT_TRUE(arm_->module(id).homed()) << id;
    EXPECT_EQ(arm_->position(id), 0.0) << id;
  }
  // 1.5 rad at 0.5 rad/s: the fake clock was moved by the polls (3 s and a little).
  const std::vector<ModuleState> s = Collect();
  EXPECT_TRUE(s[2].homed);
}

TEST_F(PowerCubeGroupTest, HomeTimesOutNamingTheModulesNotHomed) {
  std::vector<SimulatedPowerCubeConfig> configs(2);
  configs[0].id = 1;
  configs[1].id = 2;
  configs[1].initial_position = 1.5;  // 3 s at 0.5 rad/s: over the 1 s allowed
  configs[1].home_velocity = 0.5;
  arm_ = *SimulatedArm::Create(bus_, clock_, configs);
  MakeGroup({1, 2});
  const absl::Status s = group_->Home(absl::Seconds(1));
  EXPECT_EQ(s.code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_THAT(s.message(), HasSubstr("PowerCube modules 2 on bus 'virtual' not homed within 1s"));
}

TEST_F(PowerCubeGroupTest, HomeRefusesModulesInFault) {
  MakeArm(2);
  MakeGroup({1, 2});
  // 3.0 is beyond module 2's 2 rad: the module faults on this over-limit command (the send
  // itself succeeds).
  ASSERT_TRUE(group_->SendSetpoints({0.0, 3.0}, absl::Seconds(10)).ok());
  EXPECT_TRUE(arm_->fault(2));
  const absl::Status s = group_->Home(absl::Seconds(1));
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("modules 2 (position limit)"));
  EXPECT_THAT(s.message(), HasSubstr("Reset them first"));
}

TEST_F(PowerCubeGroupTest, SendSetpointsRejectsBadInputAndSendsNothing) {
  MakeArm(3);
  MakeGroup({1, 2, 3});
  const uint64_t before = bus_.frames_sent();
  absl::Status s = group_->SendSetpoints({0.0, 0.0}, kCycle);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("got 2 setpoints for a group of 3"));
  s = group_->SendSetpoints({0.0, NAN, 0.0}, kCycle);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("setpoint 1 (module 2) is nan"));
  s = group_->SendSetpoints({0.0, 0.0, 1e300}, kCycle);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("setpoint 2 (module 3) is 1e+300, not a finite float32"));
  s = group_->SendSetpoints({0.0, 0.0, 0.0}, absl::ZeroDuration());
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("step time 0"));
  EXPECT_EQ(bus_.frames_sent(), before);
}

TEST_F(PowerCubeGroupTest, BusErrorsAreReturnedWithTheirCode) {
  MakeArm(1);
  MakeGroup({1});
  host_->Close();
  absl::Status s = group_->SendSetpoints({0.0}, kCycle);
  EXPECT_EQ(s.code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(s.message(), HasSubstr("sending PowerCube frame 0x0E1 on bus 'virtual'"));
  EXPECT_EQ(group_->RefreshWatchdog().code(), absl::StatusCode::kCancelled);
  absl::StatusOr<std::vector<ModuleState>> c = group_->CollectState(kShortTimeout);
  EXPECT_EQ(c.status().code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(c.status().message(), HasSubstr("reading PowerCube answers on bus 'virtual'"));
}

TEST(CheckCycleFitsOnBusTest, SixModulesFitInFiveMillisecondsButNotInTwo) {
  EXPECT_EQ(PowerCubeCycleFrames(1), 8);
  EXPECT_TRUE(CheckCycleFitsOnBus(6, absl::Milliseconds(10)).ok());
  const absl::Status s = CheckCycleFitsOnBus(6, absl::Milliseconds(2));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("6 modules need 38 frames per cycle, "));
  EXPECT_THAT(s.message(), HasSubstr(" of a 1 Mbit/s bus; choose a longer cycle"));
  // 38 frames of 135 bits at 1 Mbit/s: 5.13 ms.
  EXPECT_TRUE(CheckCycleFitsOnBus(6, absl::Microseconds(5130)).ok());
  EXPECT_FALSE(CheckCycleFitsOnBus(6, absl::Microseconds(5129)).ok());
}

}  // namespace
}  // namespace vrc::drives
