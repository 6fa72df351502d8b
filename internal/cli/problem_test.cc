#include "internal/cli/problem.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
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

// ---------------------------------------------------------------------------------------------
// MoveIt problems: --moveit-scene, --moveit-request (MotionBenchMaker's)

class MoveItProblemTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!vrc::testing::HavePanda()) {
      GTEST_SKIP() << "no Panda at " << vrc::testing::PandaUrdfPath();
    }
    dir_ = vrc::testing::MotionBenchMakerPandaDir();
    if (!std::filesystem::is_directory(dir_ + "/box")) {
      GTEST_SKIP() << "no MotionBenchMaker problems at " << dir_;
    }
  }
  ProblemFlags Flags(const std::string& family, const std::string& number) {
    ProblemFlags flags;
    flags.robot = vrc::testing::PandaUrdfPath();
    flags.package_paths = {vrc::testing::PandaRobotsDir()};
    flags.srdf = vrc::testing::PandaSrdfPath();
    flags.moveit_scene = dir_ + "/" + family + "/scene" + number + ".yaml";
    flags.moveit_request = dir_ + "/" + family + "/request" + number + ".yaml";
    return flags;
  }
  // A copy of `from` with `old_text` replaced by `new_text` (once), in the test's temp dir.
  std::string Edited(const std::string& from, const std::string& old_text,
                     const std::string& new_text, const std::string& name) {
    std::ifstream in(from);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t at = text.find(old_text);
    EXPECT_NE(at, std::string::npos) << old_text << " not in " << from;
    if (at != std::string::npos) text.replace(at, old_text.size(), new_text);
    const std::string path = ::testing::TempDir() + "/" + name;
    std::ofstream(path) << text;
    return path;
  }
  std::string dir_;
};

TEST_F(MoveItProblemTest, BoxProblemGivesStartGoalSceneAndHeldFingers) {
  absl::StatusOr<Problem> problem = LoadProblem(Flags("box", "0001"));
  ASSERT_TRUE(problem.ok()) << problem.status();
  EXPECT_EQ(problem->name, "box/request0001");
  EXPECT_EQ(problem->group, "panda_arm");  // --group defaults to the request's
  const model::RobotModel& robot = *problem->robot;
  ASSERT_EQ(robot.num_positions(), 7);
  Eigen::VectorXd start(7);
  start << 0, -0.785, 0, -2.356, 0, 1.571, 0.785;
  EXPECT_EQ(problem->q_start, start);
  ASSERT_TRUE(problem->q_goal.has_value());
  EXPECT_DOUBLE_EQ((*problem->q_goal)[0], 0.4534448383669427);
  EXPECT_DOUBLE_EQ((*problem->q_goal)[6], -0.1898611792470702);
  // The fingers are held where the request's start state puts them (beyond the URDF's 0.04).
  EXPECT_DOUBLE_EQ(robot.link(robot.FindLink("panda_leftfinger")).frozen_position, 0.065);
  EXPECT_DOUBLE_EQ(robot.link(robot.FindLink("panda_rightfinger")).frozen_position, 0.065);
  EXPECT_EQ(problem->held_positions,
            (std::map<std::string, double>{{"panda_finger_joint1", 0.065},
                                           {"panda_finger_joint2", 0.065}}));
  ASSERT_FALSE(problem->scene.objects.empty());
  EXPECT_EQ(problem->scene.objects[0].name, "Can1");
  EXPECT_TRUE(problem->scene.attached.empty());
  // Services load the same robot from RobotArgs.
  EXPECT_THAT(RobotArgs(*problem),
              ::testing::Contains("panda_finger_joint1=0.065,panda_finger_joint2=0.065"));

  // --held-joints agreeing with the request is fine; disagreeing is refused by LoadRobot.
  ProblemFlags flags = Flags("box", "0001");
  flags.held_joints = "panda_finger_joint1=0.065";
  EXPECT_TRUE(LoadProblem(flags).ok());
  flags.held_joints = "panda_finger_joint1=0.04";
  EXPECT_THAT(LoadProblem(flags).status().message(),
              HasSubstr("joint 'panda_finger_joint1' = 0.04, but the caller holds it at 0.065"));
}

TEST_F(MoveItProblemTest, BadFlagsAndFilesAreRefusedNamingThem) {
  ProblemFlags flags = Flags("box", "0001");
  flags.group = "hand";
  absl::Status s = LoadProblem(flags).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("moveit request file '" + flags.moveit_request +
                                     "': group_name 'panda_arm' is not the --group 'hand'"));
  flags = Flags("box", "0001");
  flags.moveit_request = Edited(flags.moveit_request, "group_name: panda_arm",
                                "group_name: panda_arm_hand", "mbm_group_request.yaml");
  flags.group = "panda_arm";
  EXPECT_THAT(LoadProblem(flags).status().message(),
              HasSubstr("group_name 'panda_arm_hand' is not the --group 'panda_arm'"));
  flags = Flags("box", "0001");
  flags.srdf = "";
  EXPECT_THAT(LoadProblem(flags).status().message(),
              HasSubstr("group_name 'panda_arm' needs --srdf"));
  flags = Flags("box", "0001");
  flags.start_joints = "ready";
  EXPECT_THAT(LoadProblem(flags).status().message(),
              HasSubstr("give --start-joints or --moveit-scene/--moveit-request, not both"));
  flags = Flags("box", "0001");
  flags.moveit_scene = "";
  EXPECT_THAT(LoadProblem(flags).status().message(),
              HasSubstr("--moveit-scene and --moveit-request go together"));

  // A malformed value: the file, the key and the value.
  flags = Flags("box", "0001");
  flags.moveit_request =
      Edited(flags.moveit_request, "position: 1.7628", "position: abc", "mbm_bad_request.yaml");
  s = LoadProblem(flags).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("moveit request file '" + flags.moveit_request + "'"));
  EXPECT_THAT(s.message(), HasSubstr("goal_constraints[0].joint_constraints[1].position"));
  EXPECT_THAT(s.message(), HasSubstr("abc"));
  // A goal that leaves out a planned joint.
  flags = Flags("box", "0001");
  flags.moveit_request = Edited(flags.moveit_request, "joint_name: panda_joint1",
                                "joint_name: panda_finger_joint1", "mbm_missing_joint.yaml");
  s = LoadProblem(flags).status();
  EXPECT_THAT(s.message(), HasSubstr("goal_constraints[0]: no value for planned joint "
                                     "'panda_joint1'"));
  // A finger goal away from where the start holds it (0.065, with no tolerance).
  flags = Flags("box", "0001");
  flags.moveit_request =
      Edited(flags.moveit_request, "goal_constraints:\n  - joint_constraints:\n",
             "goal_constraints:\n  - joint_constraints:\n      - joint_name: panda_finger_joint1\n"
             "        position: 0.01\n",
             "mbm_finger_goal.yaml");
  s = LoadProblem(flags).status();
  EXPECT_THAT(s.message(), HasSubstr("joint 'panda_finger_joint1' = 0.01"));
  EXPECT_THAT(s.message(), HasSubstr("but it is held at 0.065"));
  // An object in another frame.
  flags = Flags("box", "0001");
  flags.moveit_scene =
      Edited(flags.moveit_scene, "    - id: Can1\n",
             "    - id: Can1\n      header: {frame_id: panda_hand}\n", "mbm_frame_scene.yaml");
  s = LoadProblem(flags).status();
  EXPECT_THAT(s.message(), HasSubstr("world.collision_objects[0] 'Can1': header.frame_id "
                                     "'panda_hand' is neither the robot's root 'panda_link0'"));
  // A scene matrix that differs from the SRDF's (panda_hand vs panda_link0 allowed, both ways).
  flags = Flags("box", "0001");
  flags.moveit_scene = Edited(flags.moveit_scene,
                              "    - [false, true, false, false, false, true, true, false, true, "
                              "true, true]\n",
                              "    - [false, true, true, false, false, true, true, false, true, "
                              "true, true]\n",
                              "mbm_acm_scene.yaml");
  flags.moveit_scene = Edited(flags.moveit_scene,
                              "    - [false, false, false, true, true, true, true, false, false, "
                              "false, false]\n",
                              "    - [true, false, false, true, true, true, true, false, false, "
                              "false, false]\n",
                              "mbm_acm_scene.yaml");
  s = LoadProblem(flags).status();
  EXPECT_THAT(s.message(), HasSubstr("allowed_collision_matrix: allows 'panda_link0' vs "
                                     "'panda_hand', which the robot's matrix (its SRDF's "
                                     "disable_collisions) checks"));
}

TEST_F(MoveItProblemTest, StartStateAttachedObjectsAreCarried) {
  ProblemFlags flags = Flags("box", "0001");
  flags.moveit_request =
      Edited(flags.moveit_request, "start_state:\n",
             "start_state:\n"
             "  attached_collision_objects:\n"
             "    - link_name: panda_hand\n"
             "      touch_links: [panda_leftfinger, panda_rightfinger]\n"
             "      object:\n"
             "        id: tool\n"
             "        primitives: [{type: box, dimensions: [0.02, 0.02, 0.02]}]\n"
             "        primitive_poses: [{position: [0, 0, 0.1]}]\n",
             "mbm_attached_request.yaml");
  absl::StatusOr<Problem> problem = LoadProblem(flags);
  ASSERT_TRUE(problem.ok()) << problem.status();
  ASSERT_EQ(problem->scene.attached.size(), 1u);
  const scene::AttachedObject& tool = problem->scene.attached[0];
  EXPECT_EQ(tool.name, "tool");
  EXPECT_EQ(tool.link, "panda_hand");
  EXPECT_THAT(tool.touch_links, ::testing::Contains("panda_leftfinger"));
  EXPECT_THAT(tool.touch_links, ::testing::Contains("panda_hand"));
  EXPECT_FALSE(problem->scene.objects.empty());
  // --no-attached drops it, as for a scenario's.
  flags.no_attached = true;
  problem = LoadProblem(flags);
  ASSERT_TRUE(problem.ok()) << problem.status();
  EXPECT_TRUE(problem->scene.attached.empty());
}

TEST_F(MoveItProblemTest, PoseGoalOfTheTipLink) {
  ProblemFlags flags = Flags("box", "0001");
  const std::string pose_goal =
      "goal_constraints:\n"
      "  - position_constraints:\n"
      "      - link_name: panda_link8\n"
      "        target_point_offset: {x: 0, y: 0, z: 0.1}\n"
      "        constraint_region:\n"
      "          primitives: [{type: sphere, dimensions: [0.01]}]\n"
      "          primitive_poses: [{position: [0.4, 0.1, 0.5], orientation: [0, 0, 0, 1]}]\n"
      "    orientation_constraints:\n"
      "      - link_name: panda_link8\n"
      "        orientation: [1, 0, 0, 0]\n"
      "        absolute_x_axis_tolerance: 0.01\n"
      "        absolute_y_axis_tolerance: 0.01\n"
      "        absolute_z_axis_tolerance: 0.01\n"
      "  - joint_constraints:\n";
  flags.moveit_request = Edited(flags.moveit_request, "goal_constraints:\n  - joint_constraints:\n",
                                pose_goal, "mbm_pose_goal.yaml");
  absl::StatusOr<Problem> problem = LoadProblem(flags);
  ASSERT_TRUE(problem.ok()) << problem.status();
  EXPECT_FALSE(problem->q_goal.has_value());
  ASSERT_TRUE(problem->X_WE_goal.has_value());
  // Rotated by pi about x, the offset (0, 0, 0.1) points down: the flange is 0.1 m above.
  EXPECT_TRUE(problem->X_WE_goal->translation().isApprox(Eigen::Vector3d(0.4, 0.1, 0.6)))
      << problem->X_WE_goal->translation().transpose();
  EXPECT_NEAR(problem->X_WE_goal->linear()(2, 2), -1, 1e-12);

  flags.moveit_request = Edited(flags.moveit_request, "link_name: panda_link8",
                                "link_name: panda_hand", "mbm_pose_goal_hand.yaml");
  EXPECT_THAT(LoadProblem(flags).status().message(),
              HasSubstr("goal_constraints[0].position_constraints[0].link_name 'panda_hand' is "
                        "not the tip link 'panda_link8'"));
}

}  // namespace
}  // namespace vrc::cli
