// The robot list (planner --robots): the example in data/cells, every field, every error naming
// the file, the entry and the field, and loading through LoadRobot.
#include "internal/cli/robot_list.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "internal/geometry/geometry.h"
#include "internal/testing/test_robots.h"

namespace vrc::cli {
namespace {

using ::testing::HasSubstr;

class RobotListTest : public ::testing::Test {
 protected:
  void SetUp() override {
    setenv("VRC_DATA_DIR", VRC_BINARY_DIR "/share/vrc", 1);
    dir_ = std::filesystem::path(::testing::TempDir() + "/robot_list_test").lexically_normal();
    std::filesystem::create_directories(dir_ + "/pkg");
    std::ofstream(dir_ + "/arm.urdf") << vrc::testing::PlanarArmUrdf(3);
    std::ofstream(dir_ + "/arm2.urdf") << vrc::testing::PlanarArmUrdf(2);
  }
  // Writes `text` as the list file and returns its path.
  std::string Write(const std::string& text) {
    const std::string path = dir_ + "/robots.yaml";
    std::ofstream(path) << text;
    return path;
  }
  std::string dir_;
};

TEST_F(RobotListTest, TheBundledExampleLoadsTwoRobots) {
  const std::string path = VRC_BINARY_DIR "/share/vrc/cells/two-arms.yaml";
  absl::StatusOr<std::vector<ListedRobot>> robots = LoadRobotList(path);
  ASSERT_TRUE(robots.ok()) << robots.status();
  ASSERT_EQ(robots->size(), 2u);
  EXPECT_EQ((*robots)[0].name, "arm_left");
  EXPECT_EQ((*robots)[1].name, "arm_right");
  EXPECT_EQ((*robots)[0].machinebox, "127.0.0.1:50071");
  EXPECT_EQ((*robots)[1].machinebox, "127.0.0.1:50072");
  // Both are the pick-place scenario's robot: the model every program loads by default (so that
  // `hmi move --scenario pick-place --robot-name arm_right` describes it).
  absl::StatusOr<LoadedRobot> bundled = LoadRobot(RobotFlags());
  ASSERT_TRUE(bundled.ok()) << bundled.status();
  for (const ListedRobot& r : *robots) {
    EXPECT_EQ(r.loaded.robot->content_hash(), bundled->robot->content_hash()) << r.name;
  }
}

TEST_F(RobotListTest, EveryFieldReachesTheRobotFlags) {
  std::filesystem::create_directories(dir_ + "/pkg2");
  const std::string path = Write(
      "- name: a\n"
      "  urdf: arm.urdf\n"
      "  tip_link: link_3\n"
      "  tcp: {xyz: [0, 0, 0.1], rpy: [0, 0, 1.5]}\n"
      "  package_path: [pkg, pkg2]\n"
      "  held_joints: {j9: 0.5}\n"
      "  machinebox: 127.0.0.1:7\n"
      "  collision_target: ipv4:127.0.0.1:8\n"
      "  base: {xyz: [1, 2, 3], rpy: [0, 0, 0.5]}\n"
      "  cell: table\n"
      "- name: b.2-x_y\n"
      "  urdf: " +
      dir_ +
      "/arm2.urdf\n"
      "  package_path: pkg\n"
      "  held_joints: j8=0.25\n");
  absl::StatusOr<std::vector<RobotListEntry>> entries = ReadRobotListFile(path);
  ASSERT_TRUE(entries.ok()) << entries.status();
  ASSERT_EQ(entries->size(), 2u);
  const RobotListEntry& a = (*entries)[0];
  EXPECT_EQ(a.name, "a");
  EXPECT_EQ(a.flags.urdf, dir_ + "/arm.urdf");
  EXPECT_EQ(a.flags.tip_link, "link_3");
  ASSERT_TRUE(a.flags.X_TipE.has_value());
  EXPECT_TRUE(a.flags.X_TipE->isApprox(
      geometry::PoseFromXyzRpy(Eigen::Vector3d(0, 0, 0.1), Eigen::Vector3d(0, 0, 1.5))));
  EXPECT_THAT(a.flags.package_paths, ::testing::ElementsAre(dir_ + "/pkg", dir_ + "/pkg2"));
  EXPECT_EQ(a.flags.held_positions.at("j9"), 0.5);
  EXPECT_EQ(a.machinebox, "127.0.0.1:7");
  EXPECT_EQ(a.collision_target, "ipv4:127.0.0.1:8");
  EXPECT_TRUE(a.X_WB.isApprox(
      geometry::PoseFromXyzRpy(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(0, 0, 0.5))));
  EXPECT_EQ(a.cell, "table");
  const RobotListEntry& b = (*entries)[1];
  EXPECT_EQ(b.name, "b.2-x_y");
  EXPECT_EQ(b.flags.urdf, dir_ + "/arm2.urdf");
  EXPECT_THAT(b.flags.package_paths, ::testing::ElementsAre(dir_ + "/pkg"));
  EXPECT_EQ(b.flags.held_joints, "j8=0.25");
  EXPECT_FALSE(b.flags.X_TipE.has_value());
  EXPECT_TRUE(b.machinebox.empty());
  EXPECT_TRUE(b.X_WB.isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_TRUE(b.cell.empty());
}

TEST_F(RobotListTest, LoadingUsesLoadRobotWithTheEntrysTcp) {
  const std::string path = Write(
      "- {name: three, urdf: arm.urdf, tcp: {xyz: [0, 0, 0.2]}}\n"
      "- {name: two, urdf: arm2.urdf}\n");
  absl::StatusOr<std::vector<ListedRobot>> robots = LoadRobotList(path);
  ASSERT_TRUE(robots.ok()) << robots.status();
  ASSERT_EQ(robots->size(), 2u);
  EXPECT_EQ((*robots)[0].loaded.robot->num_positions(), 3);
  EXPECT_EQ((*robots)[1].loaded.robot->num_positions(), 2);
  RobotFlags flags;
  flags.urdf = dir_ + "/arm.urdf";
  flags.tcp = "0,0,0.2,0,0,0";
  absl::StatusOr<LoadedRobot> same = LoadRobot(flags);
  ASSERT_TRUE(same.ok()) << same.status();
  EXPECT_EQ((*robots)[0].loaded.robot->content_hash(), same->robot->content_hash());
  // Both spellings of the TCP at once are refused.
  flags.X_TipE = Eigen::Isometry3d::Identity();
  EXPECT_EQ(LoadRobot(flags).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(RobotListTest, ErrorsNameTheFileTheEntryAndTheField) {
  struct Case {
    std::string text;
    absl::StatusCode code;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"[]", absl::StatusCode::kInvalidArgument, "expected a non-empty list of robots"},
      {"name: a\nurdf: arm.urdf\n", absl::StatusCode::kInvalidArgument,
       "expected a non-empty list of robots"},
      {"- [a, b]\n", absl::StatusCode::kInvalidArgument, "entry 1: expected a map"},
      {"- {urdf: arm.urdf}\n", absl::StatusCode::kInvalidArgument,
       "entry 1: field 'name' (line 1): missing"},
      {"- {name: a, urdf: arm.urdf}\n- {urdf: arm.urdf}\n", absl::StatusCode::kInvalidArgument,
       "entry 2: field 'name' (line 2): missing"},
      {"- {name: a}\n", absl::StatusCode::kInvalidArgument,
       "robot 'a' (entry 1): field 'urdf' (line 1): missing"},
      {"- {name: 'a b', urdf: arm.urdf}\n", absl::StatusCode::kInvalidArgument,
       "'a b' may hold only letters, digits"},
      {"- {name: a, urdf: arm.urdf}\n- {name: a, urdf: arm2.urdf}\n",
       absl::StatusCode::kInvalidArgument,
       "robot 'a' (entry 2): field 'name' (line 2): 'a' is also entry 1's name"},
      {"- {name: a, urdf: arm.urdf, colour: red}\n", absl::StatusCode::kInvalidArgument,
       "robot 'a' (entry 1): field 'colour' (line 1): unknown field"},
      {"- {name: a, urdf: arm.urdf, tcp: {xyz: [0, 0]}}\n", absl::StatusCode::kInvalidArgument,
       "robot 'a' (entry 1): field 'tcp.xyz' (line 1): expected a list of 3 numbers"},
      {"- {name: a, urdf: arm.urdf, tcp: [0, 0, 1]}\n", absl::StatusCode::kInvalidArgument,
       "field 'tcp' (line 1): expected {xyz: [..], rpy: [..]}"},
      {"- {name: a, urdf: arm.urdf, tcp: {xyz: [0, 0, 1], quat: [1, 0, 0, 0]}}\n",
       absl::StatusCode::kInvalidArgument, "field 'tcp.quat' (line 1): unknown field"},
      {"- {name: a, urdf: arm.urdf, tcp: {rpy: [0, .nan, 0]}}\n",
       absl::StatusCode::kInvalidArgument, "field 'tcp.rpy[1]' (line 1): is NaN"},
      {"- {name: a, urdf: missing.urdf}\n", absl::StatusCode::kNotFound,
       "robot 'a' (entry 1): field 'urdf' (line 1): file '" + dir_ + "/missing.urdf' not found"},
      {"- {name: a, urdf: arm.urdf, srdf: none.srdf}\n", absl::StatusCode::kNotFound,
       "field 'srdf' (line 1): file '" + dir_ + "/none.srdf' not found"},
      {"- {name: a, urdf: arm.urdf, package_path: [pkg, nowhere]}\n", absl::StatusCode::kNotFound,
       "field 'package_path[1]' (line 1): directory '" + dir_ + "/nowhere' not found"},
      {"- {name: a, urdf: arm.urdf, group: g}\n", absl::StatusCode::kInvalidArgument,
       "field 'group' (line 1): needs srdf"},
      {"- {name: a, urdf: arm.urdf, held_joints: {j: x}}\n", absl::StatusCode::kInvalidArgument,
       "field 'held_joints.j' (line 1): 'x' is not a number"},
      {"- {name: a, urdf: arm.urdf, machinebox: ''}\n", absl::StatusCode::kInvalidArgument,
       "field 'machinebox' (line 1): expected a non-empty string"},
      {"- {name: a, urdf: arm.urdf, base: {xyz: [0, 1]}}\n", absl::StatusCode::kInvalidArgument,
       "robot 'a' (entry 1): field 'base.xyz' (line 1): expected a list of 3 numbers"},
      {"- {name: a, urdf: arm.urdf, cell: 'my cell'}\n", absl::StatusCode::kInvalidArgument,
       "field 'cell' (line 1): 'my cell' may hold only letters, digits"},
      {"- {name: a, urdf: [arm.urdf\n", absl::StatusCode::kInvalidArgument, "malformed YAML"},
  };
  for (const Case& c : cases) {
    const std::string path = Write(c.text);
    const absl::Status s = ReadRobotListFile(path).status();
    EXPECT_EQ(s.code(), c.code) << c.text << "\n" << s;
    EXPECT_THAT(s.message(), HasSubstr("robot list file '" + path + "': ")) << c.text;
    EXPECT_THAT(s.message(), HasSubstr(c.message)) << c.text;
  }
  const absl::Status missing = ReadRobotListFile(dir_ + "/absent.yaml").status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.message(), HasSubstr("robot list file '" + dir_ + "/absent.yaml'"));
}

TEST_F(RobotListTest, LoadRobotsErrorsNameTheEntry) {
  const std::string path = Write(
      "- {name: good, urdf: arm.urdf}\n"
      "- {name: bad, urdf: arm.urdf, tip_link: no_such_link}\n");
  const absl::Status s = LoadRobotList(path).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(s.message(), HasSubstr("robot list file '" + path + "': robot 'bad' (entry 2): "));
  EXPECT_THAT(s.message(), HasSubstr("no_such_link"));
  const std::string held = Write("- {name: h, urdf: arm.urdf, held_joints: 'j1'}\n");
  EXPECT_THAT(LoadRobotList(held).status().message(),
              HasSubstr("robot 'h' (entry 1): --held-joints: 'j1' is not name=value"));
}

TEST_F(RobotListTest, ThePandaWithItsSrdf) {
  if (!vrc::testing::HavePanda()) {
    GTEST_SKIP() << "no Panda at " << vrc::testing::PandaUrdfPath();
  }
  const std::string path = Write(
      "- name: panda\n"
      "  urdf: " +
      vrc::testing::PandaUrdfPath() +
      "\n"
      "  srdf: " +
      vrc::testing::PandaSrdfPath() +
      "\n"
      "  group: panda_arm\n"
      "  package_path: " +
      vrc::testing::PandaRobotsDir() +
      "\n"
      "  held_joints: {panda_finger_joint1: 0.035, panda_finger_joint2: 0.035}\n");
  absl::StatusOr<std::vector<ListedRobot>> robots = LoadRobotList(path);
  ASSERT_TRUE(robots.ok()) << robots.status();
  EXPECT_EQ((*robots)[0].loaded.robot->num_positions(), 7);
  EXPECT_EQ((*robots)[0].loaded.group, "panda_arm");
}

}  // namespace
}  // namespace vrc::cli
