// The generated powercube6 URDF as vrc::model loads it: six joints, the limits of the design and
// of joint_limits.yaml, the meshes' triangles, the same forward kinematics as the design, and the
// Pick & Place scenario's A and B within the limits with the carried box level.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "internal/common/rng.h"
#include "internal/geometry/geometry.h"
#include "internal/model/robot_model.h"
#include "internal/scene/scenario.h"
#include "internal/testing/test_robots.h"
#include "tools/robotgen/powercube_design.h"

namespace vrc::robotgen {
namespace {

class Powercube6ModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    scenario_ = vrc::testing::PickPlaceScenario();
    robot_ = vrc::testing::PickPlaceRobot(scenario_);
  }

  const RobotDesign design_ = PowerCube6();
  scene::Scenario scenario_;
  std::unique_ptr<model::RobotModel> robot_;
};

TEST_F(Powercube6ModelTest, HasSixJointsWithTheDesignedLimits) {
  EXPECT_EQ(robot_->name(), "powercube6");
  ASSERT_EQ(robot_->num_positions(), 6);
  EXPECT_THAT(robot_->joint_names(), ::testing::ElementsAre("joint_1", "joint_2", "joint_3",
                                                            "joint_4", "joint_5", "joint_6"));
  EXPECT_EQ(robot_->links()[robot_->tip_link()].name, "tool");
  for (int i = 0; i < 6; ++i) {
    const model::JointLimits& limits = robot_->limits()[i];
    const JointDesign& joint = design_.joints[i];
    EXPECT_NEAR(limits.lower, joint.lower, 1e-9) << joint.name;
    EXPECT_NEAR(limits.upper, joint.upper, 1e-9) << joint.name;
    EXPECT_DOUBLE_EQ(limits.max_velocity, joint.max_velocity) << joint.name;
    // From joint_limits.yaml: the URDF has no acceleration, and the model's default would be
    // 2 x velocity, which differs for every joint.
    EXPECT_DOUBLE_EQ(limits.max_acceleration, joint.max_acceleration) << joint.name;
  }
}

TEST_F(Powercube6ModelTest, CollisionMeshesTotalAbout105kTriangles) {
  int total = 0;
  for (const model::Link& link : robot_->links()) {
    ASSERT_EQ(link.collision.size(), 1u) << link.name;
    EXPECT_STREQ(geometry::ShapeKind(link.collision[0].shape), "mesh") << link.name;
    total += geometry::TriangleCount(link.collision[0].shape);
  }
  EXPECT_EQ(robot_->num_links(), 8);
  EXPECT_GE(total, 100000);
  EXPECT_LE(total, 110000);
}

TEST_F(Powercube6ModelTest, ForwardKinematicsMatchesTheDesign) {
  Rng rng(7);
  std::vector<Eigen::VectorXd> qs = {Eigen::VectorXd::Zero(6), scenario_.q_start, scenario_.q_goal};
  for (int k = 0; k < 20; ++k) {
    Eigen::VectorXd q(6);
    for (int i = 0; i < 6; ++i) q[i] = rng.Uniform(-2.9, 2.9);
    qs.push_back(q);
  }
  for (const Eigen::VectorXd& q : qs) {
    const std::vector<Eigen::Isometry3d> expected = LinkPoses(design_, q);
    std::vector<Eigen::Isometry3d> X_WL;
    robot_->CalcLinkPoses(q, &X_WL);
    for (size_t i = 0; i < design_.links.size(); ++i) {
      const int index = robot_->FindLink(design_.links[i].name);
      ASSERT_GE(index, 0) << design_.links[i].name;
      EXPECT_TRUE(X_WL[index].isApprox(expected[i], 1e-9))
          << design_.links[i].name << " at q = " << q.transpose();
    }
    EXPECT_TRUE(robot_->CalcEndEffectorPose(q).isApprox(expected.back() * scenario_.X_TipE, 1e-9));
  }
}

TEST_F(Powercube6ModelTest, StartAndGoalAreWithinLimitsAndLevel) {
  EXPECT_TRUE(robot_->CheckConfiguration(scenario_.q_start, "A").ok());
  EXPECT_TRUE(robot_->CheckConfiguration(scenario_.q_goal, "B").ok());
  for (const Eigen::VectorXd& q : {scenario_.q_start, scenario_.q_goal}) {
    const Eigen::Isometry3d X_WE = robot_->CalcEndEffectorPose(q);
    EXPECT_TRUE(scene::SatisfiesHorizontal(scenario_.horizontal, X_WE.linear()));
    EXPECT_LT(scene::HorizontalDeviation(scenario_.horizontal, X_WE.linear()), 1e-9);
  }
  // The TCP is the carried box's centre: A and B are the approach poses 10 cm above the pick
  // conveyor and the place table.
  EXPECT_TRUE(robot_->CalcEndEffectorPose(scenario_.q_start)
                  .translation()
                  .isApprox(Eigen::Vector3d(0, 0.5441, 0.3595), 1e-3))
      << robot_->CalcEndEffectorPose(scenario_.q_start).translation().transpose();
  EXPECT_TRUE(robot_->CalcEndEffectorPose(scenario_.q_goal)
                  .translation()
                  .isApprox(Eigen::Vector3d(0, -0.4365, 0.4115), 1e-3))
      << robot_->CalcEndEffectorPose(scenario_.q_goal).translation().transpose();
  // The check can fail: tilting the wrist by 15 degrees breaks the 10 degree constraint.
  Eigen::VectorXd tilted = scenario_.q_start;
  tilted[4] += 15 * M_PI / 180;
  EXPECT_FALSE(scene::SatisfiesHorizontal(scenario_.horizontal,
                                          robot_->CalcEndEffectorPose(tilted).linear()));
}

}  // namespace
}  // namespace vrc::robotgen
