#include "internal/machine/machine_config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace vrc::machine {
namespace {

using ::testing::HasSubstr;

MachineConfig TwoJoints() {
  MachineConfig c;
  c.joints.resize(2);
  c.joints[0].name = "a1";
  c.joints[0].module_index = 1;
  c.joints[0].module_id = 12;
  c.joints[0].limits = {-2, 2, 1, 2};
  c.joints[1].name = "a2";
  c.joints[1].module_index = 0;
  c.joints[1].offset = 0.5;
  c.joints[1].sign = -1;
  c.joints[1].limits = {-1.5, 1.5, 0.8, 1.6};
  return c;
}

void ExpectInvalid(const MachineConfig& c, const std::string& substr) {
  const absl::Status s = ValidateMachineConfig(c);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(s.message(), HasSubstr(substr));
}

TEST(MachineConfigTest, ValidConfigPasses) { EXPECT_TRUE(ValidateMachineConfig(TwoJoints()).ok()); }

TEST(MachineConfigTest, EachBadFieldIsNamed) {
  {
    MachineConfig c;
    ExpectInvalid(c, "joints: no joint configured");
  }
  {
    MachineConfig c = TwoJoints();
    c.joints[1].name = "";
    ExpectInvalid(c, "joints[1].name is empty");
  }
  {
    MachineConfig c = TwoJoints();
    c.joints[1].name = "a1";
    ExpectInvalid(c, "joints[1].name = 'a1' is used by another joint");
  }
  {
    MachineConfig c = TwoJoints();
    c.joints[1].module_index = 1;
    ExpectInvalid(c, "joints[1].module_index = 1 is used by another joint");
  }
  {
    MachineConfig c = TwoJoints();
    c.joints[0].module_index = -1;
    ExpectInvalid(c, "joints[0].module_index = -1 must be >= 0");
  }
  {
    MachineConfig c = TwoJoints();
    c.realtime_priority = 100;
    ExpectInvalid(c, "realtime_priority = 100 must be 0..99");
  }
  {
    MachineConfig c = TwoJoints();
    c.joints[1].sign = 0.5;
    ExpectInvalid(c, "joints[1].sign = 0.5 must be +1 or -1");
  }
  {
    MachineConfig c = TwoJoints();
    c.joints[0].offset = std::nan("");
    ExpectInvalid(c, "joints[0].offset = nan must be finite");
  }
  {
    MachineConfig c = TwoJoints();
    c.joints[1].limits.max_velocity = 0;
    ExpectInvalid(c, "joint limits: joint 'a2': max_velocity = 0 must be finite and > 0");
  }
  {
    MachineConfig c = TwoJoints();
    c.cycle_period = absl::Milliseconds(60);
    ExpectInvalid(c, "cycle_period = 60ms outside [1ms, 50ms]");
  }
  {
    MachineConfig c = TwoJoints();
    c.cycle_period = absl::Microseconds(500);
    ExpectInvalid(c, "cycle_period = 500us outside [1ms, 50ms]");
  }
  {
    MachineConfig c = TwoJoints();
    c.start_tolerance = 0;
    ExpectInvalid(c, "start_tolerance = 0 must be finite and > 0");
  }
  {
    MachineConfig c = TwoJoints();
    c.stall_cycles = 0;
    ExpectInvalid(c, "stall_cycles = 0 must be >= 1");
  }
  {
    MachineConfig c = TwoJoints();
    c.silent_cycles = 0;
    ExpectInvalid(c, "silent_cycles = 0 must be >= 1");
  }
  {
    MachineConfig c = TwoJoints();
    c.state_timeout_fraction = 1;
    ExpectInvalid(c, "state_timeout_fraction = 1 must be in (0, 0.9]");
  }
  {
    MachineConfig c = TwoJoints();
    c.safety_tolerance = -0.1;
    ExpectInvalid(c, "safety_tolerance = -0.1 must be in [0, 0.5]");
  }
  {
    MachineConfig c = TwoJoints();
    c.max_following_error = std::numeric_limits<double>::infinity();
    ExpectInvalid(c, "max_following_error = inf must be finite and >= 0");
  }
  {
    MachineConfig c = TwoJoints();
    c.max_stream_queue = 0;
    ExpectInvalid(c, "max_stream_queue = 0 must be >= 1");
  }
  {
    MachineConfig c = TwoJoints();
    c.reset_timeout = absl::ZeroDuration();
    ExpectInvalid(c, "reset_timeout = 0 must be finite and > 0");
  }
  {
    MachineConfig c = TwoJoints();
    c.lease_timeout = -absl::Seconds(1);
    ExpectInvalid(c, "lease_timeout = -1s must be finite and >= 0");
  }
}

TEST(MachineConfigTest, MatchesDrives) {
  const MachineConfig c = TwoJoints();
  EXPECT_TRUE(CheckConfigMatchesDrives(c, 2, {11, 12}).ok());
  absl::Status s = CheckConfigMatchesDrives(c, 3, {11, 12, 13});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("joints: 2 configured, the drive group has 3 modules"));
  s = CheckConfigMatchesDrives(c, 2, {11, 13});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("joints[0].module_id = 12 but the drive group's module 1 "
                                     "has id 13 (joint 'a1')"));
  MachineConfig far = c;
  far.joints[0].module_index = 5;
  s = CheckConfigMatchesDrives(far, 2, {11, 12});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("joints[0].module_index = 5 outside [0, 2)"));
}

TEST(MachineConfigTest, FrameMapping) {
  const MachineConfig c = TwoJoints();
  EXPECT_EQ(ModuleFromJoint(c.joints[1], 0.25), 0.25);  // -0.25 + 0.5
  EXPECT_EQ(JointFromModule(c.joints[1], 0.25), 0.25);
  EXPECT_EQ(ModuleFromJoint(c.joints[1], 1.0), -0.5);
  EXPECT_EQ(JointFromModule(c.joints[1], -0.5), 1.0);
  EXPECT_EQ(ModuleFromJoint(c.joints[0], 1.25), 1.25);
}

TEST(MachineConfigTest, EffectiveLimitsIntersectInTheJointFrame) {
  const MachineConfig c = TwoJoints();
  // Module 0 drives a2 (sign -1, offset 0.5): module [-0.5, 1.5] is joint [-1, 1].
  const std::vector<drives::ModuleLimits> modules = {{-0.5, 1.5, 0.5, 3.0}, {-3, 1, 2.0, 1.0}};
  absl::StatusOr<std::vector<model::JointLimits>> l = EffectiveLimits(c, modules);
  ASSERT_TRUE(l.ok()) << l.status();
  EXPECT_EQ((*l)[0].lower, -2);
  EXPECT_EQ((*l)[0].upper, 1);
  EXPECT_EQ((*l)[0].max_velocity, 1);
  EXPECT_EQ((*l)[0].max_acceleration, 1.0);
  EXPECT_EQ((*l)[1].lower, -1);
  EXPECT_EQ((*l)[1].upper, 1);
  EXPECT_EQ((*l)[1].max_velocity, 0.5);
  EXPECT_EQ((*l)[1].max_acceleration, 1.6);
}

TEST(MachineConfigTest, EffectiveLimitsRefuseBadModuleLimits) {
  const MachineConfig c = TwoJoints();
  absl::StatusOr<std::vector<model::JointLimits>> l =
      EffectiveLimits(c, {{-1, 1, 1, 1}, {3.5, 4, 1, 1}});
  EXPECT_EQ(l.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(l.status().message(),
              HasSubstr("joint 'a1': configured [-2, 2] and module 1's [3.5, 4] (joint frame) do "
                        "not overlap"));
  l = EffectiveLimits(c, {{-1, 1, 0, 1}, {-1, 1, 1, 1}});
  EXPECT_EQ(l.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(l.status().message(),
              HasSubstr("joint 'a2': module 0 reports max_velocity 0, not finite and > 0"));
  l = EffectiveLimits(c, {{-1, 1, 1, 1}});
  EXPECT_EQ(l.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(l.status().message(), HasSubstr("1 module limits for 2 joints"));
}

constexpr char kUrdf[] = R"(
<robot name="two">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1.5"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="1" velocity="2"/>
  </joint>
</robot>
)";

TEST(MachineConfigTest, JointsFromModel) {
  absl::StatusOr<model::RobotModel> robot =
      model::RobotModel::LoadUrdfString(kUrdf, "/nonexistent");
  ASSERT_TRUE(robot.ok()) << robot.status();
  MachineConfig c;
  c.joints = JointsFromModel(*robot);
  ASSERT_EQ(c.joints.size(), 2u);
  EXPECT_EQ(c.joints[0].name, "shoulder");
  EXPECT_EQ(c.joints[1].name, "elbow");
  EXPECT_EQ(c.joints[1].module_index, 1);
  EXPECT_EQ(c.joints[1].sign, 1);
  EXPECT_EQ(c.joints[1].limits.upper, 2.5);
  EXPECT_EQ(c.joints[1].limits.max_velocity, 2);
  EXPECT_EQ(c.joints[1].limits.max_acceleration, 4);  // 2 x velocity without a YAML
  EXPECT_TRUE(ValidateMachineConfig(c).ok());
}

TEST(ValidateCycleFlagsTest, NamesTheFlagAndItsRange) {
  EXPECT_TRUE(ValidateCycleFlags(25, 4, 50).ok());
  EXPECT_TRUE(ValidateCycleFlags(1, 1, 0).ok());
  EXPECT_TRUE(ValidateCycleFlags(50, 1, 99).ok());
  EXPECT_EQ(ValidateCycleFlags(60, 4, 50).message(), "--cycle-ms 60 outside 1..50");
  EXPECT_EQ(ValidateCycleFlags(0, 4, 50).message(), "--cycle-ms 0 outside 1..50");
  EXPECT_EQ(ValidateCycleFlags(25, 0, 50).message(), "--stall-cycles 0 must be >= 1");
  EXPECT_EQ(ValidateCycleFlags(25, 4, 100).message(), "--rt-priority 100 outside 0..99");
  EXPECT_EQ(ValidateCycleFlags(25, 4, -1).code(), absl::StatusCode::kInvalidArgument);
}

TEST(CheckJointPositionsTest, OnePositionPerJointWithinItsLimits) {
  std::vector<JointConfig> joints(2);
  joints[0].name = "a1";
  joints[0].limits = {-2, 2, 1, 2};
  joints[1].name = "a2";
  joints[1].limits = {-1.5, 1.5, 1, 2};
  EXPECT_TRUE(CheckJointPositions(std::vector<double>{2, -1.5}, joints, "--initial-joints").ok());
  EXPECT_EQ(CheckJointPositions(std::vector<double>{0}, joints, "--initial-joints").message(),
            "--initial-joints has 1 values, the robot has 2 joints");
  const absl::Status s = CheckJointPositions(std::vector<double>{0, 1.6}, joints, "q");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "q: joint 'a2' = 1.6 outside [-1.5, 1.5]");
}

}  // namespace
}  // namespace vrc::machine
