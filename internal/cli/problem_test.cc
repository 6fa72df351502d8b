#include "internal/cli/problem.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <map>
#include <string>

#include "internal/testing/test_robots.h"

namespace vrc::cli {
namespace {

using ::testing::HasSubstr;

class LoadRobotTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // The bundled data as the build lays it out (the vrc_data target).
    setenv("VRC_DATA_DIR", VRC_BINARY_DIR "/share/vrc", 1);
    arm_urdf_ = ::testing::TempDir() + "/load_robot_test_arm.urdf";
    std::ofstream(arm_urdf_) << vrc::testing::PlanarArmUrdf(3);
  }
  std::string arm_urdf_;
};

TEST_F(LoadRobotTest, ScenarioPathResolvesBareNamesInTheDataDir) {
  EXPECT_EQ(ScenarioPath("pick-place"), VRC_BINARY_DIR "/share/vrc/scenarios/pick-place.yaml");
  EXPECT_EQ(ScenarioPath("cells/a.yaml"), "cells/a.yaml");
  EXPECT_EQ(ScenarioPath("b.yaml"), "b.yaml");
}

TEST_F(LoadRobotTest, NoFlagsLoadTheBundledPickPlaceRobotWithItsTipAndTcp) {
  absl::StatusOr<LoadedRobot> loaded = LoadRobot(RobotFlags());
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  ASSERT_TRUE(loaded->scenario.has_value());
  EXPECT_EQ(loaded->urdf, loaded->scenario->robot_urdf);
  EXPECT_EQ(loaded->tip_link, "tool");
  EXPECT_EQ(loaded->robot->num_positions(), 6);
  EXPECT_TRUE(loaded->robot->X_TipE().isApprox(loaded->scenario->X_TipE));
  EXPECT_FALSE(loaded->robot->X_TipE().isApprox(Eigen::Isometry3d::Identity()));

  // A scenario named explicitly gives the same robot.
  RobotFlags named;
  named.scenario = "pick-place";
  absl::StatusOr<LoadedRobot> same = LoadRobot(named);
  ASSERT_TRUE(same.ok()) << same.status();
  EXPECT_EQ(same->robot->content_hash(), loaded->robot->content_hash());
}

TEST_F(LoadRobotTest, FlagsOverrideTheScenariosTipAndTcp) {
  RobotFlags flags;
  flags.tcp = "0,0,0.2,0,0,0";
  absl::StatusOr<LoadedRobot> loaded = LoadRobot(flags);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_TRUE(loaded->robot->X_TipE().translation().isApprox(Eigen::Vector3d(0, 0, 0.2)));
  EXPECT_TRUE(loaded->robot->X_TipE().linear().isApprox(Eigen::Matrix3d::Identity()));
}

TEST_F(LoadRobotTest, AUrdfLoadsWithoutAScenario) {
  RobotFlags flags;
  flags.urdf = arm_urdf_;
  flags.tip_link = "link_2";
  absl::StatusOr<LoadedRobot> loaded = LoadRobot(flags);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_FALSE(loaded->scenario.has_value());
  EXPECT_EQ(loaded->urdf, arm_urdf_);
  EXPECT_EQ(loaded->tip_link, "link_2");
  EXPECT_EQ(loaded->robot->num_positions(), 2);  // the chain ends at the tip link
  EXPECT_TRUE(loaded->robot->X_TipE().isApprox(Eigen::Isometry3d::Identity()));
}

TEST_F(LoadRobotTest, BadFlagsAreRefusedNamingThem) {
  RobotFlags both;
  both.scenario = "pick-place";
  both.urdf = arm_urdf_;
  absl::StatusOr<LoadedRobot> loaded = LoadRobot(both);
  EXPECT_EQ(loaded.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(loaded.status().message(), "give at most one of --scenario and --robot");

  RobotFlags tcp;
  tcp.tcp = "1,2";
  loaded = LoadRobot(tcp);
  EXPECT_EQ(loaded.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(loaded.status().message(), "--tcp needs 6 values x,y,z,rx,ry,rz (m, rad), got 2");

  RobotFlags missing;
  missing.scenario = "no-such-scenario";
  loaded = LoadRobot(missing);
  EXPECT_EQ(loaded.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(loaded.status().message(), HasSubstr("no-such-scenario.yaml"));
}

// ---------------------------------------------------------------------------------------------
// MoveIt robots: --srdf, --group, --held-joints, named states

TEST(HeldJointsTest, ParsesAndFormatsExactly) {
  absl::StatusOr<std::map<std::string, double>> held =
      ParseHeldJoints(" a=0.065, b = -1e-3", "--held-joints");
  ASSERT_TRUE(held.ok()) << held.status();
  EXPECT_EQ(*held, (std::map<std::string, double>{{"a", 0.065}, {"b", -1e-3}}));
  EXPECT_EQ(FormatHeldJoints(*held), "a=0.065,b=-0.001");
  const std::map<std::string, double> third = {{"c", 1.0 / 3}};
  EXPECT_EQ(*ParseHeldJoints(FormatHeldJoints(third), "x"), third);
  EXPECT_TRUE(ParseHeldJoints("", "x")->empty());
  EXPECT_THAT(ParseHeldJoints("a", "--held-joints").status().message(),
              HasSubstr("--held-joints: 'a' is not name=value"));
  EXPECT_THAT(ParseHeldJoints("=1", "--held-joints").status().message(),
              HasSubstr("'=1' is not name=value"));
  EXPECT_THAT(ParseHeldJoints("a=x", "--held-joints").status().message(),
              HasSubstr("--held-joints a: 'x' is not a finite number"));
  EXPECT_THAT(ParseHeldJoints("a=1,a=2", "--held-joints").status().message(),
              HasSubstr("joint 'a' given twice"));
}

class PandaFlagsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!vrc::testing::HavePanda()) {
      GTEST_SKIP() << "no Panda at " << vrc::testing::PandaUrdfPath();
    }
  }
  ProblemFlags Flags(const std::string& start, const std::string& goal) {
    ProblemFlags flags;
    flags.robot = vrc::testing::PandaUrdfPath();
    flags.package_paths = {vrc::testing::PandaRobotsDir()};
    flags.srdf = vrc::testing::PandaSrdfPath();
    flags.group = "panda_arm";
    flags.start_joints = start;
    flags.goal_joints = goal;
    return flags;
  }
};

TEST_F(PandaFlagsTest, NamedStatesAndHeldFingers) {
  ProblemFlags flags = Flags("ready", "extended");
  flags.held_joints = "panda_finger_joint1=0.065,panda_finger_joint2=0.065";
  absl::StatusOr<Problem> problem = LoadProblem(flags);
  ASSERT_TRUE(problem.ok()) << problem.status();
  EXPECT_EQ(problem->robot->num_positions(), 7);
  EXPECT_EQ(problem->group, "panda_arm");
  EXPECT_TRUE(problem->q_start.isApprox(*problem->robot->NamedConfiguration("ready")));
  EXPECT_DOUBLE_EQ((*problem->q_goal)[5], 1.571);
  const model::RobotModel& robot = *problem->robot;
  EXPECT_DOUBLE_EQ(robot.link(robot.FindLink("panda_rightfinger")).frozen_position, 0.065);
  EXPECT_THAT(RobotArgs(*problem),
              ::testing::ElementsAre("--robot", flags.robot, "--tip-link", "", "--package-path",
                                     flags.package_paths[0], "--srdf", flags.srdf, "--group",
                                     "panda_arm", "--held-joints",
                                     "panda_finger_joint1=0.065,panda_finger_joint2=0.065"));
  // Numbers still work beside names.
  flags.goal_joints = "0,-0.785,0,-2.356,0,1.571,0.785";
  problem = LoadProblem(flags);
  ASSERT_TRUE(problem.ok()) << problem.status();
  EXPECT_TRUE(problem->q_goal->isApprox(problem->q_start));
}

TEST_F(PandaFlagsTest, BadMoveItFlagsAreRefusedNamingThem) {
  ProblemFlags flags = Flags("ready", "sideways");
  EXPECT_THAT(LoadProblem(flags).status().message(),
              HasSubstr("--goal-joints: no group_state 'sideways' of group 'panda_arm' (its "
                        "states: ready, extended, transport)"));
  flags = Flags("ready", "ready");
  flags.srdf = "";
  absl::Status s = LoadProblem(flags).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("--group panda_arm needs --srdf"));
  flags = Flags("ready", "ready");
  flags.group = "";
  s = LoadProblem(flags).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("the SRDF's groups: panda_arm, hand, panda_arm_hand"));
  flags = Flags("ready", "ready");
  flags.held_joints = "panda_finger_joint3=0";
  EXPECT_THAT(LoadProblem(flags).status().message(),
              HasSubstr("held joint 'panda_finger_joint3' is not a joint of the URDF"));
  // RobotFlags' map and text must agree.
  RobotFlags robot;
  robot.urdf = flags.robot;
  robot.package_paths = flags.package_paths;
  robot.srdf = flags.srdf;
  robot.held_joints = "panda_finger_joint1=0.01";
  robot.held_positions = {{"panda_finger_joint1", 0.02}};
  EXPECT_THAT(LoadRobot(robot).status().message(),
              HasSubstr("joint 'panda_finger_joint1' = 0.01, but the caller holds it at 0.02"));
  robot.held_positions = {{"panda_finger_joint1", 0.01}};
  robot.group = "panda_arm";
  EXPECT_TRUE(LoadRobot(robot).ok());
}

}  // namespace
}  // namespace vrc::cli
