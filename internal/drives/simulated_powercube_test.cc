// The simulated PowerCube as the host sees it: frames sent through a VirtualBus endpoint, answers
// read back from it, time on a FakeClock.
#include "internal/drives/simulated_powercube.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "internal/drives/powercube_protocol.h"

namespace vrc::drives {
namespace {

namespace pc = powercube;
using canbus::CanFrame;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

std::vector<uint8_t> Bytes(const CanFrame& f) {
  return std::vector<uint8_t>(f.data.begin(), f.data.begin() + f.dlc);
}

class SimulatedPowerCubeTest : public ::testing::Test {
 protected:
  void SetUp() override { host_ = bus_.Attach(); }

  // Module 3: [-2, 2] rad, 1 rad/s, `acc` rad/s^2.
  SimulatedPowerCube& Make(double acc = 1000, bool sync = false, double initial = 0) {
    SimulatedPowerCubeConfig c;
    c.id = 3;
    c.limits = {-2.0, 2.0, 1.0, acc};
    c.sync_motion = sync;
    c.initial_position = initial;
    absl::StatusOr<std::unique_ptr<SimulatedPowerCube>> m =
        SimulatedPowerCube::Create(bus_, clock_, c);
    EXPECT_TRUE(m.ok()) << m.status();
    module_ = *std::move(m);
    return *module_;
  }

  void Send(const absl::StatusOr<CanFrame>& f) {
    ASSERT_TRUE(f.ok()) << f.status();
    ASSERT_TRUE(host_->Send(*f).ok());
  }

  // The answer already queued (the virtual bus delivers synchronously).
  CanFrame Answer() {
    absl::StatusOr<canbus::TimedFrame> f = host_->Receive(absl::ZeroDuration());
    EXPECT_TRUE(f.ok()) << f.status();
    return f.ok() ? f->frame : CanFrame{};
  }

  void ExpectNoAnswer() {
    absl::StatusOr<canbus::TimedFrame> f = host_->Receive(absl::ZeroDuration());
    EXPECT_EQ(f.status().code(), absl::StatusCode::kDeadlineExceeded)
        << "unexpected frame 0x" << std::hex << (f.ok() ? f->frame.id : 0);
  }

  float QueryFloat(pc::Param p) {
    Send(pc::EncodeGetParam(3, p));
    absl::StatusOr<pc::Answer> a = pc::DecodeAnswer(Answer());
    EXPECT_TRUE(a.ok()) << a.status();
    absl::StatusOr<float> v = pc::ParamFloat(*a, p);
    EXPECT_TRUE(v.ok()) << v.status();
    return v.ok() ? *v : NAN;
  }

  uint32_t QueryState() {
    Send(pc::EncodeGetParam(3, pc::Param::kActState));
    absl::StatusOr<pc::Answer> a = pc::DecodeAnswer(Answer());
    EXPECT_TRUE(a.ok()) << a.status();
    absl::StatusOr<uint32_t> v = pc::ParamU32(*a, pc::Param::kActState);
    EXPECT_TRUE(v.ok()) << v.status();
    return v.ok() ? *v : 0;
  }

  // Sends a plain FSTEP and checks its acknowledge [0x0B, 0x06].
  void Step(float position, uint16_t time_ms) {
    Send(pc::EncodeStep(3, position, time_ms));
    const CanFrame ack = Answer();
    EXPECT_EQ(ack.id, 0x0A3u);
    EXPECT_THAT(Bytes(ack), ElementsAre(0x0B, 0x06));
  }

  void Advance(double ms) {
    clock_.Advance(std::chrono::nanoseconds(static_cast<int64_t>(std::llround(ms * 1e6))));
  }

  FakeClock clock_;
  canbus::VirtualBus bus_;
  std::unique_ptr<canbus::CanBus> host_;
  std::unique_ptr<SimulatedPowerCube> module_;
};

TEST_F(SimulatedPowerCubeTest, AnswersParameterQueries) {
  Make(/*acc=*/8.0);
  // 1.0f = 0x3F800000: GETPARAM answer [0x0A, 0x48, 00 00 80 3F] from 0x0A0 + 3.
  Send(pc::EncodeGetParam(3, pc::Param::kActFMaxVel));
  const CanFrame a = Answer();
  EXPECT_EQ(a.id, 0x0A3u);
  EXPECT_THAT(Bytes(a), ElementsAre(0x0A, 0x48, 0x00, 0x00, 0x80, 0x3F));
  EXPECT_EQ(QueryFloat(pc::Param::kActFMinPos), -2.0f);
  EXPECT_EQ(QueryFloat(pc::Param::kActFMaxPos), 2.0f);
  EXPECT_EQ(QueryFloat(pc::Param::kActFMaxAcc), 8.0f);
  EXPECT_EQ(QueryFloat(pc::Param::kActFPos), 0.0f);
  // Idle, not homed, no fault: only RAMP_END.
  EXPECT_EQ(QueryState(), pc::state_bits::kRampEnd);
  Send(pc::EncodeGetParam(3, pc::Param::kDefVersion));
  EXPECT_EQ(*pc::ParamU16(*pc::DecodeAnswer(Answer()), pc::Param::kDefVersion), 0x3518);
  EXPECT_EQ(module_->frames_handled(), 7u);
  ExpectNoAnswer();
}

TEST_F(SimulatedPowerCubeTest, StepWithinLimitsArrivesOnTime) {
  Make(/*acc=*/1000);  // the jump to 1 rad/s takes 1 ms: feasible in the first substep
  Step(0.1f, 100);
  Advance(50);
  EXPECT_NEAR(module_->position(), 0.05, 1e-6);
  EXPECT_TRUE(QueryState() & pc::state_bits::kMotion);
  Advance(50);
  EXPECT_NEAR(QueryFloat(pc::Param::kActFPos), 0.1f, 1e-6);
  // No next step: it brakes from 1 rad/s (a 0.5 mm overshoot at 1000 rad/s^2) and settles.
  Advance(100);
  EXPECT_NEAR(module_->position(), 0.1f, 1e-9);
  EXPECT_EQ(module_->velocity(), 0);
  EXPECT_EQ(QueryState(), pc::state_bits::kRampEnd);
  EXPECT_FALSE(module_->fault());
}

TEST_F(SimulatedPowerCubeTest, StepLagsWhenAskedForMoreAccelerationThanItHas) {
  Make(/*acc=*/1.0);
  Step(0.05f, 100);  // 0.5 rad/s average: within 1 rad/s, but 1 rad/s^2 cannot get there
  Advance(100);
  // At most 1 rad/s^2 from rest: under a*t^2/2 = 5 mm after 100 ms, far from 50 mm.
  const double at_step_end = module_->position();
  EXPECT_GT(at_step_end, 0.0);
  EXPECT_LT(at_step_end, 0.0051);
  EXPECT_FALSE(module_->fault());
  EXPECT_TRUE(QueryState() & pc::state_bits::kMotion);
  Advance(3000);  // it catches up and stops on the target
  EXPECT_NEAR(module_->position(), 0.05f, 1e-9);
  EXPECT_EQ(QueryState(), pc::state_bits::kRampEnd);
}

// A host's plan at exactly the top velocity and acceleration (1 rad/s, 2 rad/s^2: a trapezoid over
// 1 rad), sent as 25 ms steps: the module ends every step on its target (float32 exact), at a
// velocity within the limit that changes by at most a_max * 25 ms per step. (The earlier model
// re-planned greedily within a_max per substep and lagged ~0.04 rad behind such a plan.)
TEST_F(SimulatedPowerCubeTest, AHostsPlanAtFullVelocityAndAccelerationIsFollowedExactly) {
  Make(/*acc=*/2.0);
  constexpr double kA = 2.0, kT = 0.025;
  auto q = [&](double t) {  // accelerate 0.5 s, cruise 0.5 s, decelerate 0.5 s
    if (t <= 0.5) return 0.5 * kA * t * t;
    if (t <= 1.0) return 0.25 + (t - 0.5);
    if (t <= 1.5) return 1.0 - 0.5 * kA * (1.5 - t) * (1.5 - t);
    return 1.0;
  };
  double max_error = 0, last_v = 0;
  for (int k = 1; k <= 60; ++k) {
    const float target = static_cast<float>(q(k * kT));
    Step(target, 25);
    const double v = module_->velocity();
    // Within the limit up to the float32 rounding of the positions (~1e-7 rad per 25 ms).
    EXPECT_LE(std::abs(v), 1.0 + 1e-5) << "step " << k;
    EXPECT_LE(std::abs(v - last_v), kA * kT * (1 + 1e-4)) << "step " << k;
    last_v = v;
    Advance(25);
    max_error = std::max(max_error, std::abs(double{QueryFloat(pc::Param::kActFPos)} - target));
  }
  EXPECT_EQ(max_error, 0) << "behind the plan";
  EXPECT_FALSE(module_->fault()) << module_->fault_reason();
  Advance(200);
  EXPECT_NEAR(module_->position(), 1.0, 1e-6);
}

// A host that plans at exactly the top velocity sends positions rounded to float32 on the wire:
// the step lengths then differ from max_velocity * step time by an ulp or two, which must not
// read as a velocity fault.
TEST_F(SimulatedPowerCubeTest, StepsAtExactlyTopVelocityInFloat32AreAccepted) {
  Make(/*acc=*/1000, /*sync=*/false, /*initial=*/0.5);
  for (int k = 1; k <= 56; ++k) {
    Step(static_cast<float>(0.5 + 0.025 * k), 25);  // 1 rad/s, the module's maximum
    ASSERT_FALSE(module_->fault()) << "step " << k << ": " << module_->fault_reason();
    Advance(25);
  }
  EXPECT_NEAR(module_->position(), 1.9, 1e-6);
}

TEST_F(SimulatedPowerCubeTest, StepOverTheVelocityLimitFaults) {
  Make();
  Step(0.2f, 100);  // 2 rad/s for a 1 rad/s module
  EXPECT_TRUE(module_->fault());
  EXPECT_THAT(module_->fault_reason(), HasSubstr("velocity limit"));
  EXPECT_THAT(module_->fault_reason(), HasSubstr("max velocity 1"));
  const uint32_t state = QueryState();
  EXPECT_EQ(state & (pc::state_bits::kError | pc::state_bits::kTowError | pc::state_bits::kHalt),
            pc::state_bits::kError | pc::state_bits::kTowError | pc::state_bits::kHalt);
  EXPECT_EQ(pc::FaultReason(state), "following error");
  Advance(200);
  EXPECT_EQ(module_->position(), 0.0);
  // In fault, motion commands are acknowledged but not processed.
  Step(0.05f, 100);
  Advance(200);
  EXPECT_EQ(module_->position(), 0.0);
  EXPECT_TRUE(module_->fault());
}

TEST_F(SimulatedPowerCubeTest, TargetOutsideThePositionLimitsFaults) {
  Make();
  Step(2.5f, 10000);
  EXPECT_TRUE(module_->fault());
  EXPECT_THAT(module_->fault_reason(),
              HasSubstr("position limit: step target 2.5 outside [-2, 2]"));
  EXPECT_EQ(pc::FaultReason(QueryState()), "position limit");
}

TEST_F(SimulatedPowerCubeTest, ResetClearsAFaultAndTheModuleMovesAgain) {
  Make();
  Step(0.2f, 100);
  ASSERT_TRUE(module_->fault());
  Send(pc::EncodeReset(3));
  EXPECT_THAT(Bytes(Answer()), ElementsAre(0x00));
  EXPECT_FALSE(module_->fault());
  EXPECT_FALSE(module_->halted());
  EXPECT_EQ(module_->fault_reason(), "");
  Step(0.05f, 100);
  Advance(100);
  EXPECT_NEAR(module_->position(), 0.05, 1e-6);
}

TEST_F(SimulatedPowerCubeTest, WatchdogIsArmedByTheFirstRefreshAndTripsWithoutOne) {
  Make();
  Advance(1000);  // not armed yet: no refresh needed
  EXPECT_FALSE(module_->fault());
  EXPECT_FALSE(module_->watchdog_armed());
  Send(pc::BroadcastWatchdog());
  ExpectNoAnswer();  // broadcasts are not answered
  EXPECT_TRUE(module_->watchdog_armed());
  Advance(99);
  Send(pc::BroadcastWatchdog());
  Advance(99);
  EXPECT_FALSE(module_->fault());
  Step(0.5f, 1000);  // moving at 0.5 rad/s when the watchdog trips
  Advance(100);      // 100 ms after the last refresh
  EXPECT_TRUE(module_->fault());
  EXPECT_EQ(module_->fault_reason(), "watchdog timeout");
  const uint32_t state = QueryState();
  EXPECT_EQ(pc::FaultReason(state), "watchdog timeout");
  EXPECT_TRUE(state & pc::state_bits::kCommError);
  // It stopped where it was at the trip: 1 ms into the step, 0.5 mm; it does not move on.
  const double at_trip = module_->position();
  EXPECT_NEAR(at_trip, 0.0005, 1e-9);
  Advance(500);
  EXPECT_EQ(module_->position(), at_trip);
}

TEST_F(SimulatedPowerCubeTest, ResetAfterAWatchdogTripRestartsTheWatchdogPeriod) {
  Make();
  Send(pc::BroadcastWatchdog());
  Advance(150);
  ASSERT_TRUE(module_->fault());
  Send(pc::EncodeReset(3));
  Answer();
  EXPECT_FALSE(module_->fault());
  Advance(99);
  EXPECT_FALSE(module_->fault());
  Advance(1);
  EXPECT_EQ(module_->fault_reason(), "watchdog timeout");
}

TEST_F(SimulatedPowerCubeTest, HaltStopsAndMotionIsIgnoredUntilReset) {
  Make();
  Step(0.1f, 200);
  Advance(100);
  Send(pc::EncodeHalt(3));
  EXPECT_THAT(Bytes(Answer()), ElementsAre(0x02));
  const double stopped = module_->position();
  EXPECT_NEAR(stopped, 0.05, 1e-6);
  EXPECT_TRUE(module_->halted());
  EXPECT_FALSE(module_->fault());
  EXPECT_TRUE(QueryState() & pc::state_bits::kHalt);
  Step(0.2f, 1000);
  Advance(500);
  EXPECT_EQ(module_->position(), stopped);
  Send(pc::EncodeReset(3));
  Answer();
  Step(0.2f, 1000);
  Advance(1000);
  EXPECT_NEAR(module_->position(), 0.2, 1e-6);
}

TEST_F(SimulatedPowerCubeTest, BroadcastHaltStopsTheModule) {
  Make();
  Step(0.1f, 200);
  Advance(100);
  Send(pc::BroadcastHalt());
  ExpectNoAnswer();
  const double stopped = module_->position();
  Advance(100);
  EXPECT_EQ(module_->position(), stopped);
  EXPECT_TRUE(module_->halted());
}

TEST_F(SimulatedPowerCubeTest, HomeMovesToZeroAndSetsHomed) {
  Make(/*acc=*/2.0, /*sync=*/false, /*initial=*/1.0);
  EXPECT_FALSE(module_->homed());
  Send(pc::EncodeHome(3));
  EXPECT_THAT(Bytes(Answer()), ElementsAre(0x01));
  // At half the max velocity, 0.5 rad/s: 1 rad takes over 2 s.
  Advance(1000);
  EXPECT_FALSE(module_->homed());
  EXPECT_GT(module_->position(), 0.4);
  EXPECT_LT(module_->position(), 0.6);
  Advance(2000);
  EXPECT_TRUE(module_->homed());
  EXPECT_EQ(module_->position(), 0.0);
  EXPECT_EQ(QueryState(), pc::state_bits::kHome | pc::state_bits::kRampEnd);
}

TEST_F(SimulatedPowerCubeTest, SyncMotionStepWaitsForStartMove) {
  Make(/*acc=*/1000, /*sync=*/true);
  EXPECT_TRUE(module_->sync_motion());
  Step(0.05f, 100);
  Advance(100);
  EXPECT_EQ(module_->position(), 0.0);
  EXPECT_TRUE(QueryState() & pc::state_bits::kInProgress);  // a step is buffered
  Send(pc::BroadcastStartMove());
  ExpectNoAnswer();
  Advance(50);
  EXPECT_NEAR(module_->position(), 0.025, 1e-6);
  Advance(50);
  EXPECT_NEAR(module_->position(), 0.05, 1e-6);
}

TEST_F(SimulatedPowerCubeTest, ConfigWriteSwitchesSyncMotion) {
  Make();
  EXPECT_FALSE(module_->sync_motion());
  Send(pc::EncodeSetParamU32(3, pc::Param::kActConfig, pc::config_bits::kSyncMotion));
  EXPECT_THAT(Bytes(Answer()), ElementsAre(0x08, 0x39));
  EXPECT_TRUE(module_->sync_motion());
  Send(pc::EncodeGetParam(3, pc::Param::kActConfig));
  EXPECT_EQ(*pc::ParamU32(*pc::DecodeAnswer(Answer()), pc::Param::kActConfig),
            pc::config_bits::kSyncMotion);
  Step(0.05f, 100);
  Advance(200);
  EXPECT_EQ(module_->position(), 0.0);  // waiting for STARTMOVE now
}

TEST_F(SimulatedPowerCubeTest, ExtendedStepIsAnsweredWithPositionAndShortState) {
  Make();
  Step(0.05f, 100);
  Advance(50);
  Send(pc::EncodeStep(3, 0.05f, 50, /*extended=*/true));
  const absl::StatusOr<pc::ExtendedAnswer> e = pc::DecodeExtended(*pc::DecodeAnswer(Answer()));
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_NEAR(e->position, 0.025, 1e-6);
  EXPECT_EQ(e->short_state, pc::short_state_bits::kMotion);
}

TEST_F(SimulatedPowerCubeTest, IgnoresFramesForOthersAndWhatItCannotDo) {
  Make();
  Send(pc::EncodeGetParam(4, pc::Param::kActFPos));  // another module's query
  ExpectNoAnswer();
  EXPECT_EQ(module_->frames_handled(), 0u);
  EXPECT_EQ(module_->frames_ignored(), 0u);
  CanFrame gear = *pc::EncodeGetParam(3, pc::Param::kActFPos);
  gear.data[1] = 0x01;  // PARID_DEF_FGEARRATIO: not simulated
  ASSERT_TRUE(host_->Send(gear).ok());
  ExpectNoAnswer();
  CanFrame ramp = *pc::EncodeStep(3, 0.1f, 10);
  ramp.data[1] = static_cast<uint8_t>(pc::MotionType::kFRamp);  // not simulated
  ASSERT_TRUE(host_->Send(ramp).ok());
  ExpectNoAnswer();
  EXPECT_EQ(module_->frames_ignored(), 2u);
  EXPECT_EQ(module_->frames_handled(), 0u);
}

TEST_F(SimulatedPowerCubeTest, DisconnectedModuleIsSilentAndItsWatchdogTrips) {
  Make();
  Send(pc::BroadcastWatchdog());
  module_->SetConnected(false);
  Send(pc::BroadcastWatchdog());  // not received
  Send(pc::EncodeGetParam(3, pc::Param::kActFPos));
  ExpectNoAnswer();
  Advance(100);
  EXPECT_EQ(module_->fault_reason(), "watchdog timeout");
}

TEST_F(SimulatedPowerCubeTest, CreateValidatesTheConfig) {
  SimulatedPowerCubeConfig c;
  c.id = 0;
  absl::StatusOr<std::unique_ptr<SimulatedPowerCube>> m =
      SimulatedPowerCube::Create(bus_, clock_, c);
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(m.status().message(), HasSubstr("module id 0"));

  c = {};
  c.limits = {1.0, -1.0, 1.0, 1.0};
  m = SimulatedPowerCube::Create(bus_, clock_, c);
  EXPECT_THAT(m.status().message(), HasSubstr("min position 1 is not below max position -1"));

  c = {};
  c.limits.max_velocity = 0;
  m = SimulatedPowerCube::Create(bus_, clock_, c);
  EXPECT_THAT(m.status().message(), HasSubstr("max velocity must be > 0, got 0"));

  c = {};
  c.initial_position = 5;
  m = SimulatedPowerCube::Create(bus_, clock_, c);
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(m.status().message(), HasSubstr("initial position 5 is outside"));

  c = {};
  c.watchdog_timeout = absl::ZeroDuration();
  m = SimulatedPowerCube::Create(bus_, clock_, c);
  EXPECT_THAT(m.status().message(), HasSubstr("watchdog timeout must be > 0"));
}

TEST_F(SimulatedPowerCubeTest, StateMayBeReadFromAnotherThreadWhileFramesArrive) {
  Make();
  std::atomic<bool> stop{false};
  std::thread reader([&] {
    while (!stop.load()) {
      const double p = module_->position();
      EXPECT_GE(p, -1e-9);
      EXPECT_LE(p, 0.5 + 1e-3);
      (void)module_->state_word();
    }
  });
  for (int k = 1; k <= 500; ++k) {
    Send(pc::EncodeStep(3, static_cast<float>(0.001 * k), 10));
    host_->Receive(absl::ZeroDuration()).IgnoreError();
    Advance(10);
  }
  stop.store(true);
  reader.join();
  EXPECT_NEAR(module_->position(), 0.5, 1e-3);
  EXPECT_FALSE(module_->fault());
}

TEST(SimulatedArmTest, CreatesModulesOneToN) {
  FakeClock clock;
  canbus::VirtualBus bus;
  absl::StatusOr<std::unique_ptr<SimulatedArm>> arm = SimulatedArm::Create(bus, clock, 4);
  ASSERT_TRUE(arm.ok()) << arm.status();
  EXPECT_THAT((*arm)->module_ids(), ElementsAre(1, 2, 3, 4));
  EXPECT_EQ((*arm)->module(4).id(), 4);
  EXPECT_THAT((*arm)->positions(), ElementsAre(0, 0, 0, 0));

  for (int bad : {0, 32}) {
    absl::StatusOr<std::unique_ptr<SimulatedArm>> a = SimulatedArm::Create(bus, clock, bad);
    EXPECT_EQ(a.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(a.status().message(), HasSubstr(absl::StrCat("1..31 modules, not ", bad)));
  }
  SimulatedPowerCubeConfig c;
  c.id = 7;
  absl::StatusOr<std::unique_ptr<SimulatedArm>> twice =
      SimulatedArm::Create(bus, clock, std::vector<SimulatedPowerCubeConfig>{c, c});
  EXPECT_EQ(twice.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(twice.status().message(), HasSubstr("module id 7 appears twice"));
}

TEST(SimulatedArmModulesTest, MapsEachJointToItsModuleWithHeadroom) {
  std::vector<SimulatedJoint> joints(3);
  joints[0] = {.module_id = 4,
               .offset = 0.5,
               .sign = -1,
               .joint_limits = {-1, 2, 1, 3},
               .initial_position = std::nullopt};
  joints[1] = {.module_id = 2,
               .offset = 0,
               .sign = 1,
               .joint_limits = {0.2, 0.6, 0.1, 0.5},
               .initial_position = std::nullopt};
  joints[2] = {.module_id = 7,
               .offset = 0.1,
               .sign = 1,
               .joint_limits = {-1, 1, 1, 1},
               .initial_position = 0.25};
  const std::vector<SimulatedPowerCubeConfig> c = SimulatedArmModules(joints);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0].id, 4);
  // -q + 0.5 over [-1, 2]: [-1.5, 1.5].
  EXPECT_DOUBLE_EQ(c[0].limits.min_position, -1.5);
  EXPECT_DOUBLE_EQ(c[0].limits.max_position, 1.5);
  EXPECT_DOUBLE_EQ(c[0].limits.max_velocity, 1 * kSimulatedDriveHeadroom);
  EXPECT_DOUBLE_EQ(c[0].limits.max_acceleration, 3 * kSimulatedDriveHeadroom);
  EXPECT_DOUBLE_EQ(c[0].initial_position, 0.5);  // joint at 0
  EXPECT_DOUBLE_EQ(c[1].initial_position, 0.4);  // 0 is outside [0.2, 0.6]: the middle
  EXPECT_DOUBLE_EQ(c[2].initial_position, 0.35);
  for (const SimulatedPowerCubeConfig& m : c) EXPECT_TRUE(m.homed);
}

}  // namespace
}  // namespace vrc::drives
