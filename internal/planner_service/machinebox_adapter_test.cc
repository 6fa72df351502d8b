// MachineBoxAdapter without a box: the start check the session relies on, an unreachable box,
// and a box cycle back to the proto the planner relays.
#include "internal/planner_service/machinebox_adapter.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace vrc::rpc {
namespace {

using ::testing::ElementsAre;
using ::testing::StartsWith;

TEST(MachineBoxAdapterTest, CheckStartIsTheBoxsStartTolerance) {
  MachineBoxAdapter box("127.0.0.1:1");
  const planner::BoxState state{{"a1", "a2"}, {0.1, 0.2}, 0.004};
  const std::vector<double> close{0.104, 0.2};
  EXPECT_TRUE(box.CheckStart(close, state).ok());
  const std::vector<double> far{0.3, 0.2};
  EXPECT_EQ(box.CheckStart(far, state),
            absl::FailedPreconditionError("start joint 'a1' = 0.3 but the arm is at 0.1 (machine "
                                          "box start tolerance 0.005): plan from the measured "
                                          "position"));
  const std::vector<double> short_start{0.1};
  EXPECT_EQ(box.CheckStart(short_start, state).code(), absl::StatusCode::kInvalidArgument);
}

TEST(MachineBoxAdapterTest, AnUnreachableBoxIsUnavailableNamingIt) {
  MachineBoxAdapter box("127.0.0.1:1");
  EXPECT_EQ(box.address(), "127.0.0.1:1");
  absl::StatusOr<planner::BoxState> state = box.WaitForRest(absl::Seconds(1), 0.001);
  EXPECT_EQ(state.status().code(), absl::StatusCode::kUnavailable) << state.status();
  EXPECT_THAT(std::string(state.status().message()), StartsWith("machine box 127.0.0.1:1: "));
}

TEST(MachineBoxAdapterTest, ACycleCrossesWithEveryField) {
  planner::ExecutionProgress p;
  p.cycle = 12;
  p.mode = planner::BoxMode::kStream;
  p.setpoint = {0.1, 0.2};
  p.measured = {0.11, 0.19};
  p.following_error = {-0.01, 0.01};
  p.trajectory_time_s = 0.048;
  p.trajectory_end_s = 2.5;
  v1::ExecutionProgress out;
  ExecutionProgressToProto(p, &out);
  EXPECT_EQ(out.cycle(), 12);
  EXPECT_EQ(out.state(), v1::MACHINE_STATE_STREAM);
  EXPECT_THAT(out.setpoint().values(), ElementsAre(0.1, 0.2));
  EXPECT_THAT(out.measured().values(), ElementsAre(0.11, 0.19));
  EXPECT_THAT(out.following_error().values(), ElementsAre(-0.01, 0.01));
  EXPECT_EQ(out.trajectory_time_s(), 0.048);
  EXPECT_EQ(out.trajectory_end_s(), 2.5);
}

TEST(MachineBoxAdapterTest, EveryModeHasItsProtoState) {
  const std::vector<std::pair<planner::BoxMode, v1::MachineState>> modes = {
      {planner::BoxMode::kUnspecified, v1::MACHINE_STATE_UNSPECIFIED},
      {planner::BoxMode::kIdle, v1::MACHINE_STATE_IDLE},
      {planner::BoxMode::kTrajectory, v1::MACHINE_STATE_TRAJECTORY},
      {planner::BoxMode::kStream, v1::MACHINE_STATE_STREAM},
      {planner::BoxMode::kStopping, v1::MACHINE_STATE_STOPPING},
      {planner::BoxMode::kFault, v1::MACHINE_STATE_FAULT},
      {planner::BoxMode::kShutdown, v1::MACHINE_STATE_SHUTDOWN},
  };
  for (const auto& [mode, state] : modes) {
    planner::ExecutionProgress p;
    p.mode = mode;
    v1::ExecutionProgress out;
    ExecutionProgressToProto(p, &out);
    EXPECT_EQ(out.state(), state) << v1::MachineState_Name(state);
  }
}

}  // namespace
}  // namespace vrc::rpc
