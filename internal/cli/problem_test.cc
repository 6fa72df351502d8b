#include "internal/cli/problem.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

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

}  // namespace
}  // namespace vrc::cli
