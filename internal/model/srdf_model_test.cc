// RobotModel with an SRDF: planning groups on a URDF tree, held joints, named configurations, the
// disable_collisions pairs, and the hashes; on a small tree written here and on MoveIt's Panda
// (../shared/robots, skipped when absent).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <string>

#include "internal/model/robot_model.h"
#include "internal/testing/test_robots.h"

namespace vrc::model {
namespace {

using ::testing::AllOf;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

// base -j1-> a -j2-> b -j3-> c, a finger on b (prismatic f, mimicked by g), and a second branch
// base -jx-> x.
constexpr char kTreeUrdf[] = R"(<?xml version="1.0"?>
<robot name="tree">
  <link name="base"/>
  <link name="a"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="b"/>
  <link name="c"/>
  <link name="tool"/>
  <link name="f"/>
  <link name="g"/>
  <link name="x"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>
    <origin xyz="0 0 0.3"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 1 0"/>
    <origin xyz="0 0 0.3"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="flange" type="fixed"><parent link="c"/><child link="tool"/>
    <origin xyz="0 0 0.1"/></joint>
  <joint name="f" type="prismatic"><parent link="b"/><child link="f"/><axis xyz="1 0 0"/>
    <limit lower="0.01" upper="0.04" effort="1" velocity="0.1"/></joint>
  <joint name="g" type="prismatic"><parent link="b"/><child link="g"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.04" effort="1" velocity="0.1"/><mimic joint="f" multiplier="2" offset="0.001"/></joint>
  <joint name="jx" type="revolute"><parent link="base"/><child link="x"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
)";

std::string WriteSrdf(std::string name, const std::string& body) {
  std::replace(name.begin(), name.end(), '/', '_');  // parameterised tests: "Name/3"
  const std::string path = ::testing::TempDir() + "/" + name + ".srdf";
  std::ofstream(path) << "<robot name='tree'>" << body << "</robot>";
  return path;
}

absl::StatusOr<RobotModel> LoadTree(const std::string& srdf_body, const std::string& group,
                                    LoadOptions options = {}) {
  options.srdf_path =
      WriteSrdf(::testing::UnitTest::GetInstance()->current_test_info()->name(), srdf_body);
  options.group = group;
  return RobotModel::LoadUrdfString(kTreeUrdf, ::testing::TempDir(), options);
}

constexpr char kArm[] =
    "<group name='arm'><chain base_link='base' tip_link='tool'/></group>"
    "<group_state name='up' group='arm'><joint name='j1' value='0.1'/>"
    "<joint name='j2' value='0.2'/><joint name='j3' value='0.3'/><joint name='f' value='9'/>"
    "</group_state>"
    "<disable_collisions link1='base' link2='a' reason='Adjacent'/>";

TEST(SrdfModelTest, ChainGroupPlansItsJointsAndHoldsTheRest) {
  absl::StatusOr<RobotModel> robot = LoadTree(kArm, "arm");
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_EQ(robot->group(), "arm");
  EXPECT_TRUE(robot->has_srdf());
  EXPECT_THAT(robot->joint_names(), ElementsAre("j1", "j2", "j3"));
  EXPECT_EQ(robot->tip_link(), robot->FindLink("tool"));
  EXPECT_DOUBLE_EQ(robot->link(robot->FindLink("f")).frozen_position, 0.01);  // 0 clamped
  EXPECT_DOUBLE_EQ(robot->link(robot->FindLink("g")).frozen_position, 0.0);
  EXPECT_EQ(robot->link(robot->FindLink("x")).q_index, -1);
  ASSERT_EQ(robot->srdf_disabled_collisions().size(), 1u);
  EXPECT_EQ(robot->srdf_disabled_collisions()[0].link_a, robot->FindLink("base"));
  EXPECT_EQ(robot->srdf_disabled_collisions()[0].link_b, robot->FindLink("a"));
  EXPECT_EQ(robot->srdf_disabled_collisions()[0].reason, "Adjacent");
  // The group_state's value for the held finger is ignored.
  absl::StatusOr<Eigen::VectorXd> up = robot->NamedConfiguration("up");
  ASSERT_TRUE(up.ok()) << up.status();
  EXPECT_TRUE(up->isApprox(Eigen::Vector3d(0.1, 0.2, 0.3)));
  EXPECT_THAT(robot->NamedConfigurationNames(), ElementsAre("up"));
  const absl::StatusOr<Eigen::VectorXd> down = robot->NamedConfiguration("down");
  EXPECT_EQ(down.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(down.status().message(),
              AllOf(HasSubstr("'down'"), HasSubstr("group 'arm'"), HasSubstr("states: up")));
}

TEST(SrdfModelTest, HeldPositionsAreTakenAsGivenAndMimicsFollow) {
  LoadOptions options;
  options.held_positions = {{"f", 0.065}, {"jx", -3.0}, {"j1", 7.0}, {"flange", 1.0}};
  absl::StatusOr<RobotModel> robot = LoadTree(kArm, "arm", options);
  ASSERT_TRUE(robot.ok()) << robot.status();
  // Beyond the URDF limits, not clamped; the planned j1 and the fixed flange are ignored.
  EXPECT_DOUBLE_EQ(robot->link(robot->FindLink("f")).frozen_position, 0.065);
  EXPECT_DOUBLE_EQ(robot->link(robot->FindLink("g")).frozen_position, 2 * 0.065 + 0.001);
  EXPECT_DOUBLE_EQ(robot->link(robot->FindLink("x")).frozen_position, -3.0);
  EXPECT_EQ(robot->num_positions(), 3);

  options.held_positions = {{"f", 0.02}, {"g", 0.03}};
  robot = LoadTree(kArm, "arm", options);
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_DOUBLE_EQ(robot->link(robot->FindLink("g")).frozen_position, 0.03);  // given wins

  options.held_positions = {{"nothing", 0.0}};
  EXPECT_THAT(LoadTree(kArm, "arm", options).status().message(),
              HasSubstr("held joint 'nothing' is not a joint of the URDF"));
  options.held_positions = {{"f", std::nan("")}};
  EXPECT_THAT(LoadTree(kArm, "arm", options).status().message(),
              HasSubstr("held joint 'f' = nan is not finite"));
}

TEST(SrdfModelTest, HashCoversGroupHeldValuesAndPairs) {
  const absl::StatusOr<RobotModel> plain =
      RobotModel::LoadUrdfString(kTreeUrdf, ::testing::TempDir(),
                                 LoadOptions{.package_paths = {},
                                             .base_link = "",
                                             .tip_link = "tool",
                                             .X_TipE = Eigen::Isometry3d::Identity(),
                                             .joint_limits_yaml = "",
                                             .srdf_path = "",
                                             .group = "",
                                             .held_positions = {}});
  ASSERT_TRUE(plain.ok()) << plain.status();
  const absl::StatusOr<RobotModel> arm = LoadTree(kArm, "arm");
  ASSERT_TRUE(arm.ok()) << arm.status();
  // Same joints planned, same held values: only the SRDF's pairs differ.
  EXPECT_NE(plain->collision_hash(), arm->collision_hash());
  EXPECT_NE(plain->content_hash(), arm->content_hash());
  LoadOptions held;
  held.held_positions = {{"f", 0.02}};
  const absl::StatusOr<RobotModel> arm_held = LoadTree(kArm, "arm", held);
  ASSERT_TRUE(arm_held.ok());
  EXPECT_NE(arm->collision_hash(), arm_held->collision_hash());
  const absl::StatusOr<RobotModel> arm_again = LoadTree(kArm, "arm");
  EXPECT_EQ(arm->collision_hash(), arm_again->collision_hash());
  const absl::StatusOr<RobotModel> short_arm = LoadTree(
      "<group name='short'><chain base_link='base' tip_link='b'/></group>"
      "<disable_collisions link1='base' link2='a' reason='Adjacent'/>",
      "short");
  ASSERT_TRUE(short_arm.ok()) << short_arm.status();
  EXPECT_EQ(short_arm->num_positions(), 2);
  EXPECT_NE(arm->collision_hash(), short_arm->collision_hash());
}

TEST(SrdfModelTest, JointAndLinkListsAndSubgroups) {
  // <joint>s and <link>s (a link brings its parent joint), through a subgroup.
  absl::StatusOr<RobotModel> robot = LoadTree(
      "<group name='lower'><joint name='j1'/><link name='b'/></group>"
      "<group name='all'><group name='lower'/><joint name='j3'/></group>",
      "all");
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_THAT(robot->joint_names(), ElementsAre("j1", "j2", "j3"));
  EXPECT_EQ(robot->tip_link(), robot->FindLink("c"));
  // A tip further out along fixed joints is the same chain.
  LoadOptions to_tool;
  to_tool.tip_link = "tool";
  robot = LoadTree(
      "<group name='lower'><joint name='j1'/><link name='b'/></group>"
      "<group name='all'><group name='lower'/><joint name='j3'/></group>",
      "all", to_tool);
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_EQ(robot->tip_link(), robot->FindLink("tool"));
  // The only group is taken when none is named.
  robot = LoadTree("<group name='one'><joint name='jx'/></group>", "");
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_EQ(robot->group(), "one");
  EXPECT_THAT(robot->joint_names(), ElementsAre("jx"));
  EXPECT_EQ(robot->link(robot->FindLink("a")).q_index, -1);
}

struct BadGroup {
  std::string srdf;
  std::string group;
  std::vector<std::string> message_parts;
};

class SrdfModelBadTest : public ::testing::TestWithParam<BadGroup> {};

TEST_P(SrdfModelBadTest, IsInvalidArgumentNamingTheCulprit) {
  const absl::StatusOr<RobotModel> robot = LoadTree(GetParam().srdf, GetParam().group);
  ASSERT_FALSE(robot.ok());
  EXPECT_EQ(robot.status().code(), absl::StatusCode::kInvalidArgument) << robot.status();
  for (const std::string& part : GetParam().message_parts) {
    EXPECT_THAT(robot.status().message(), HasSubstr(part));
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, SrdfModelBadTest,
    ::testing::Values(
        BadGroup{"<group name='gap'><joint name='j1'/><joint name='j3'/></group>",
                 "gap",
                 {".srdf: group 'gap'", "joint 'j2' lies between", "one serial path"}},
        BadGroup{"<group name='fork'><joint name='j1'/><joint name='jx'/></group>",
                 "fork",
                 {"group 'fork'", "different branches", "one serial path"}},
        BadGroup{"<group name='a'><joint name='j1'/></group><group name='b'/>",
                 "",
                 {"name the planning group", "a, b"}},
        BadGroup{"<group name='a'><joint name='j1'/></group>", "z", {"no planning group 'z'"}},
        BadGroup{"<group name='a'><joint name='nope'/></group>",
                 "a",
                 {"group 'a'", "joint 'nope' is not in the URDF"}},
        BadGroup{"<group name='a'><link name='nope'/></group>", "a", {"link 'nope'"}},
        BadGroup{"<group name='a'><chain base_link='c' tip_link='a'/></group>",
                 "a",
                 {"chain from 'c' to 'a' is no path"}},
        BadGroup{"<group name='a'><link name='tool'/></group>", "a", {"no joint to plan"}},
        BadGroup{"<group name='a'><joint name='f'/></group>",
                 "a",
                 {"joint 'g' mimics the planned joint 'f'"}},
        BadGroup{"<group name='a'><joint name='j1'/></group>"
                 "<disable_collisions link1='a' link2='ghost'/>",
                 "a",
                 {".srdf: <disable_collisions link1='a' link2='ghost'>",
                  "link 'ghost' is not in the URDF"}},
        BadGroup{"<group name='a'><joint name='j1'/></group>"
                 "<group_state name='s' group='a'><joint name='q' value='0'/></group_state>",
                 "a",
                 {"group_state 's'", "joint 'q' is not in the URDF"}},
        BadGroup{"<group name='a'><joint name='j1'/><joint name='j2'/></group>"
                 "<group_state name='s' group='a'><joint name='j1' value='0'/></group_state>",
                 "a",
                 {"group_state 's'", "no value for its joint 'j2'"}}));

TEST(SrdfModelTest, GroupNeedsAnSrdfAndTipMustSpanTheGroup) {
  LoadOptions options;
  options.group = "arm";
  EXPECT_THAT(RobotModel::LoadUrdfString(kTreeUrdf, ".", options).status().message(),
              HasSubstr("planning group 'arm' needs an SRDF"));
  LoadOptions short_tip;
  short_tip.tip_link = "b";
  const absl::StatusOr<RobotModel> robot = LoadTree(kArm, "arm", short_tip);
  EXPECT_THAT(robot.status().message(),
              AllOf(HasSubstr("group 'arm' plans joints [j1, j2, j3]"), HasSubstr("has [j1, j2]")));
}

// ---------------------------------------------------------------------------------------------
// The Panda

using testing::LoadPanda;

#define SKIP_WITHOUT_PANDA() \
  if (!testing::HavePanda()) GTEST_SKIP() << "no Panda at " << testing::PandaUrdfPath()

TEST(PandaModelTest, ArmGroupPlansSevenJointsAndHoldsTheFingers) {
  SKIP_WITHOUT_PANDA();
  absl::StatusOr<RobotModel> robot = LoadPanda("panda_arm");
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_EQ(robot->num_positions(), 7);
  EXPECT_THAT(robot->joint_names(),
              ElementsAre("panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4",
                          "panda_joint5", "panda_joint6", "panda_joint7"));
  EXPECT_EQ(robot->link(robot->tip_link()).name, "panda_link8");
  for (const char* name : {"panda_hand", "panda_leftfinger", "panda_rightfinger"}) {
    const int l = robot->FindLink(name);
    ASSERT_GE(l, 0) << name;
    EXPECT_FALSE(robot->link(l).collision.empty()) << name << " has collision geometry";
    EXPECT_EQ(robot->link(l).q_index, -1);
  }
  // Default: 0, inside [0, 0.04].
  EXPECT_DOUBLE_EQ(robot->link(robot->FindLink("panda_leftfinger")).frozen_position, 0.0);
  EXPECT_DOUBLE_EQ(robot->link(robot->FindLink("panda_rightfinger")).frozen_position, 0.0);
  EXPECT_EQ(robot->srdf_disabled_collisions().size(), 34u);
  // joint_limits.yaml beside the SRDF: its velocity, acceleration and (kept) jerk.
  EXPECT_DOUBLE_EQ(robot->limits()[0].max_velocity, 2.175);  // the URDF says 2.3925
  EXPECT_DOUBLE_EQ(robot->limits()[1].max_acceleration, 1.875);
  EXPECT_DOUBLE_EQ(robot->limits()[0].max_jerk, 300.0);

  absl::StatusOr<Eigen::VectorXd> ready = robot->NamedConfiguration("ready");
  ASSERT_TRUE(ready.ok()) << ready.status();
  Eigen::VectorXd expected(7);
  expected << 0, -0.785, 0, -2.356, 0, 1.571, 0.785;
  EXPECT_TRUE(ready->isApprox(expected)) << ready->transpose();
  EXPECT_TRUE(robot->CheckConfiguration(*ready).ok());
  EXPECT_THAT(robot->NamedConfigurationNames(), ElementsAre("ready", "extended", "transport"));

  // MoveIt's requests open the fingers to 0.065, beyond the URDF's 0.04: held as given.
  absl::StatusOr<RobotModel> open =
      LoadPanda("panda_arm", {{"panda_finger_joint1", 0.065}, {"panda_finger_joint2", 0.065}});
  ASSERT_TRUE(open.ok()) << open.status();
  EXPECT_DOUBLE_EQ(open->link(open->FindLink("panda_leftfinger")).frozen_position, 0.065);
  EXPECT_DOUBLE_EQ(open->link(open->FindLink("panda_rightfinger")).frozen_position, 0.065);
  // The mimic joint follows when only the driving finger is given.
  absl::StatusOr<RobotModel> one = LoadPanda("panda_arm", {{"panda_finger_joint1", 0.065}});
  ASSERT_TRUE(one.ok()) << one.status();
  EXPECT_DOUBLE_EQ(one->link(one->FindLink("panda_rightfinger")).frozen_position, 0.065);
  EXPECT_EQ(one->collision_hash(), open->collision_hash());
  EXPECT_NE(open->collision_hash(), robot->collision_hash());
  EXPECT_NE(open->content_hash(), robot->content_hash());
  // The fingers move apart along the hand's y axis.
  std::vector<Eigen::Isometry3d> X_WL_closed, X_WL_open;
  robot->CalcLinkPoses(*ready, &X_WL_closed);
  open->CalcLinkPoses(*ready, &X_WL_open);
  const int left = robot->FindLink("panda_leftfinger"),
            right = robot->FindLink("panda_rightfinger");
  EXPECT_NEAR((X_WL_open[left].translation() - X_WL_open[right].translation()).norm() -
                  (X_WL_closed[left].translation() - X_WL_closed[right].translation()).norm(),
              0.13, 1e-9);
}

TEST(PandaModelTest, OtherGroups) {
  SKIP_WITHOUT_PANDA();
  // The hand plans panda_finger_joint1, which panda_finger_joint2 mimics: not supported (a held
  // joint cannot follow a planned one), and said so.
  EXPECT_THAT(LoadPanda("hand").status().message(),
              AllOf(HasSubstr("group 'hand'"),
                    HasSubstr("'panda_finger_joint2' mimics the planned joint")));
  // Arm and hand together would plan a finger that the other mimics.
  EXPECT_THAT(LoadPanda("panda_arm_hand").status().message(),
              HasSubstr("mimics the planned joint 'panda_finger_joint1'"));
  EXPECT_THAT(LoadPanda("").status().message(),
              HasSubstr("the SRDF's groups: panda_arm, hand, panda_arm_hand"));
}

}  // namespace
}  // namespace vrc::model
