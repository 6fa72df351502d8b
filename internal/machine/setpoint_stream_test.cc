#include "internal/machine/setpoint_stream.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <vector>

namespace vrc::machine {
namespace {

using ::testing::HasSubstr;

constexpr double kCycle = 0.025;
const MonoTime kT0{};

MachineConfig Config() {
  MachineConfig c;
  c.joints.resize(2);
  c.joints[0].name = "a1";
  c.joints[1].name = "a2";
  c.cycle_period = absl::Milliseconds(25);
  c.stall_cycles = 2;
  c.max_stream_queue = 3;
  return c;
}

const std::vector<model::JointLimits> kLimits = {{-2, 2, 1, 2}, {-1.5, 1.5, 0.8, 1.6}};

Eigen::VectorXd V(double a, double b) { return Eigen::Vector2d(a, b); }
CommandHistory AtRestAt(double a, double b) { return {V(a, b), V(0, 0)}; }

class SetpointStreamTest : public ::testing::Test {
 protected:
  SetpointStreamTest() : stream_(Config(), kLimits) { stream_.Open(); }

  absl::StatusOr<PushOutcome> Push(int64_t sequence, std::vector<double> q) {
    return stream_.Push(sequence, q, kT0, kT0, commanded_, measured_);
  }
  // One cycle as the controller runs it: plan, the commanded motion advances, slot done.
  StreamCycle Cycle() {
    StreamCycle c = stream_.PlanCycle(commanded_);
    if (c.has_setpoint) {
      commanded_ = Advance(c.first ? nullptr : &commanded_, c.setpoint, kCycle);
    } else {
      commanded_.v.setZero();
    }
    if (c.slot) stream_.SlotDone(*c.slot, c.generation);
    return c;
  }

  SetpointStream stream_;
  CommandHistory commanded_ = AtRestAt(0, 0);
  Eigen::VectorXd measured_ = V(0, 0);
};

TEST_F(SetpointStreamTest, PlaysOneSlotPerCycleFromTheFirstQueued) {
  EXPECT_EQ(stream_.generation(), 1);
  StreamCycle idle = Cycle();
  EXPECT_FALSE(idle.has_setpoint);
  EXPECT_FALSE(idle.slot.has_value());
  EXPECT_FALSE(stream_.started());
  ASSERT_EQ(*Push(10, {0.001, 0}), PushOutcome::kQueued);
  ASSERT_EQ(*Push(11, {0.002, 0}), PushOutcome::kQueued);
  EXPECT_EQ(stream_.queued(), 2);

  StreamCycle c10 = Cycle();
  EXPECT_TRUE(c10.first);
  EXPECT_EQ(c10.slot, 10);
  EXPECT_EQ(c10.generation, 1);
  ASSERT_TRUE(c10.played.has_value());
  EXPECT_EQ(c10.played->sequence, 10);
  EXPECT_EQ(c10.what(), "stream setpoint 10");
  EXPECT_TRUE(stream_.started());
  StreamCycle c11 = Cycle();
  EXPECT_FALSE(c11.first);
  EXPECT_EQ(c11.slot, 11);
  EXPECT_DOUBLE_EQ(c11.setpoint[0], 0.002);
  EXPECT_EQ(c11.transition, StreamCycle::Transition::kNone);
}

TEST_F(SetpointStreamTest, RefusesBadSetpointsAndLeavesTheStreamAsItWas) {
  EXPECT_EQ(Push(1, {0, 0, 0}).status().message(), "setpoint 1 has 3 joints, expected 2");
  EXPECT_EQ(Push(1, {0.1, 0}).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(Push(1, {0.1, 0}).status().message(),
              HasSubstr("joint 'a1': stream starts at 0.1 but the measured position is 0"));
  ASSERT_TRUE(Push(5, {0, 0}).ok());
  EXPECT_EQ(Push(5, {0, 0}).status().message(), "setpoint sequence 5 is a duplicate");
  EXPECT_EQ(Push(4, {0, 0}).status().message(), "setpoint sequence 4 is not after 5");
  // From rest, 0.01 rad in one cycle is 0.4 rad/s, 16 rad/s^2.
  const absl::Status jump = Push(6, {0.01, 0}).status();
  EXPECT_EQ(jump.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(jump.message(), HasSubstr("setpoint 6: joint 'a1' acceleration"));
  EXPECT_THAT(Push(6, {3, 0}).status().message(), HasSubstr("setpoint 6: joint 'a1' position 3"));
  ASSERT_TRUE(Push(6, {0, 0}).ok());
  ASSERT_TRUE(Push(7, {0, 0}).ok());
  EXPECT_EQ(Push(8, {0, 0}).status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(stream_.queued(), 3);
  stream_.Close();
  EXPECT_EQ(Push(8, {0, 0}).status().message(), "setpoint 8: the stream is closed");
}

TEST_F(SetpointStreamTest, ASetpointForASlotThatIsOverIsLate) {
  ASSERT_TRUE(Push(0, {0, 0}).ok());
  Cycle();  // slot 0
  Cycle();  // slot 1: a stall at rest, nothing sent
  EXPECT_EQ(*Push(1, {0, 0}), PushOutcome::kLate);
  EXPECT_EQ(*Push(2, {0, 0}), PushOutcome::kQueued);
  EXPECT_EQ(Push(1, {0, 0}).status().message(), "setpoint sequence 1 is not after 2");
}

TEST_F(SetpointStreamTest, StallsAreBridgedByBrakingAndTheWatchdogTripsAfterStallCyclesPlusOne) {
  ASSERT_TRUE(Push(0, {0, 0}).ok());
  Cycle();
  commanded_ = CommandHistory{V(0, 0), V(0.4, 0)};  // moving, as if it had been for a while
  StreamCycle s1 = Cycle();
  EXPECT_TRUE(s1.stall);
  EXPECT_EQ(s1.slot, 1);
  ASSERT_TRUE(s1.has_setpoint);
  EXPECT_EQ(s1.what(), "braking through the missing stream setpoint 1");
  EXPECT_LT(commanded_.v[0], 0.4);  // braked
  EXPECT_TRUE(Cycle().stall);       // slot 2
  StreamCycle trip = Cycle();       // slot 3: the third stall in a row, over the limit of 2
  EXPECT_EQ(trip.transition, StreamCycle::Transition::kFault);
  EXPECT_EQ(trip.reason,
            "setpoint stream stalled for 3 cycles: no setpoint for more than the stall limit of 2 "
            "cycles, the watchdog halted the arm");
  EXPECT_FALSE(trip.has_setpoint);
  EXPECT_FALSE(trip.slot.has_value());
  EXPECT_FALSE(stream_.open());
}

TEST_F(SetpointStreamTest, AfterAGapTheNextSetpointIsCheckedAgainstTheBrakedState) {
  ASSERT_TRUE(Push(0, {0, 0}).ok());
  Cycle();
  commanded_ = CommandHistory{V(0, 0), V(0.4, 0)};
  Cycle();  // slot 1 bridged: 0.4 rad/s braked by 2 rad/s^2 * 25 ms to 0.35 rad/s
  EXPECT_NEAR(commanded_.v[0], 0.35, 1e-12);
  // Rejoining the original path (0.4 rad/s from 0: 0.02 at slot 2) needs 4 rad/s^2.
  const absl::Status s = Push(2, {0.02, 0}).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("(after 1 missing setpoints the arm was braked: re-plan"));
  // Carrying on at the braked velocity is fine, and the cycle says what it plays.
  ASSERT_TRUE(Push(2, {commanded_.q[0] + 0.35 * kCycle, 0}).ok());
  StreamCycle c = Cycle();
  EXPECT_THAT(c.what(), HasSubstr("stream setpoint 2 (after 1 missing setpoints"));
}

TEST_F(SetpointStreamTest, AClosedStreamPlaysItsQueueThenEndsAtRestOrBraking) {
  ASSERT_TRUE(Push(0, {0, 0}).ok());
  stream_.Close();
  EXPECT_TRUE(Cycle().played.has_value());
  StreamCycle end = Cycle();
  EXPECT_EQ(end.transition, StreamCycle::Transition::kIdle);
  EXPECT_EQ(end.reason, "stream finished");
  EXPECT_FALSE(stream_.open());

  stream_.Open();
  EXPECT_EQ(stream_.generation(), 2);
  ASSERT_TRUE(Push(0, {0, 0}).ok());
  Cycle();
  stream_.Close();
  commanded_ = CommandHistory{V(0, 0), V(0.4, 0)};
  StreamCycle braking = Cycle();
  EXPECT_EQ(braking.transition, StreamCycle::Transition::kStopping);
  EXPECT_EQ(braking.reason, "stream finished while moving: braking");
  EXPECT_EQ(braking.what(), "stream braking");
  EXPECT_TRUE(braking.has_setpoint);

  stream_.Open();
  stream_.Close();
  StreamCycle closed = Cycle();
  EXPECT_EQ(closed.transition, StreamCycle::Transition::kIdle);
  EXPECT_EQ(closed.reason, "stream closed");
}

}  // namespace
}  // namespace vrc::machine
