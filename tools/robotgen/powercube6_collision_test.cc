// The collision checker on the bundled arm's meshes: what the unit tests of internal/collision show
// on box robots, here with the 105k-triangle meshes, where the remembered verdicts and contact
// witnesses of mesh pairs come into play.
#include <gtest/gtest.h>

#include <filesystem>
#include <iostream>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "internal/collision/fcl_checker.h"
#include "internal/common/rng.h"
#include "internal/model/robot_model.h"
#include "internal/scene/scenario.h"

namespace vrc::collision {
namespace {

const std::filesystem::path kShare = std::filesystem::path(VRC_BINARY_DIR) / "share" / "vrc";

// A walk on a lattice of 0.05 rad steps from A, as the planner's nodes lie on one: each step moves
// every joint by -1, 0 or +1 lattice steps. At every step the walking checker (with its history:
// last contact, remembered self-pair verdicts) must answer as a fresh clone, and the link-poses
// entry point (no joint values, nothing remembered) as well.
TEST(Powercube6CollisionTest, HistoryAndRememberedSelfVerdictsNeverChangeAVerdict) {
  absl::StatusOr<scene::Scenario> scenario =
      scene::LoadScenarioFile((kShare / "scenarios" / "pick-place.yaml").string());
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  absl::StatusOr<model::RobotModel> robot = model::RobotModel::LoadUrdfFile(scenario->robot_urdf);
  ASSERT_TRUE(robot.ok()) << robot.status();
  absl::StatusOr<std::unique_ptr<FclCollisionChecker>> walker =
      FclCollisionChecker::Create(*robot, scenario->scene);
  ASSERT_TRUE(walker.ok()) << walker.status();

  Rng rng(5);
  // Around a configuration where the arm touches itself (the first of a seeded uniform sample),
  // so that the walk crosses in and out of self-contact.
  const auto is_link = [&](const std::string& name) { return robot->FindLink(name) >= 0; };
  Eigen::VectorXd q_folded(robot->num_positions());
  for (int tries = 0;; ++tries) {
    ASSERT_LT(tries, 10000) << "no self-contact found";
    for (int j = 0; j < q_folded.size(); ++j) {
      q_folded[j] = rng.Uniform(robot->limits()[j].lower, robot->limits()[j].upper);
    }
    const Contact contact = *(*walker)->FindContact(q_folded);
    if (is_link(contact.a) && is_link(contact.b)) break;
  }
  int free = 0, world = 0, self = 0;
  std::vector<Eigen::Isometry3d> X_WL;
  const auto walk = [&](const Eigen::VectorXd& q_origin) {
    std::vector<int> k(q_origin.size(), 0);
    Eigen::VectorXd q = q_origin;
    for (int step = 0; step < 1000; ++step) {
      for (int j = 0; j < q.size(); ++j) {
        // Back towards the origin when far from it, so that the walk meets the same values again.
        const int move = static_cast<int>(rng.Uniform(0, 3)) - 1;
        k[j] = std::abs(k[j] + move) > 6 ? k[j] - move : k[j] + move;
        q[j] = std::clamp(q_origin[j] + k[j] * 0.05, robot->limits()[j].lower,
                          robot->limits()[j].upper);
      }
      auto fresh = (*walker)->Clone();
      const bool expected = *fresh->IsConfigurationFree(q);
      ASSERT_EQ(*(*walker)->IsConfigurationFree(q), expected) << "step " << step;
      robot->CalcLinkPoses(q, &X_WL);
      ASSERT_EQ(*(*walker)->AreLinkPosesFree(X_WL), expected) << "step " << step;
      if (expected) {
        ++free;
        continue;
      }
      const Contact contact = *fresh->FindContact(q);
      ++(is_link(contact.b) || contact.b == "carried_box" ? self : world);
    }
  };
  walk(scenario->q_start);  // A: above the conveyor, among the workspace
  walk(q_folded);
  std::cout << "free " << free << ", workspace contacts " << world << ", self contacts " << self
            << "\n";
  // The walk must meet free space, the workspace and the arm itself, else it proves little.
  EXPECT_GT(free, 200);
  EXPECT_GT(world, 100);
  EXPECT_GT(self, 50);
}

}  // namespace
}  // namespace vrc::collision
