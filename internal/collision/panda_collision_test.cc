// MoveIt's Panda (../shared/robots, skipped when absent) through FclCollisionChecker: the SRDF's
// allowed-collision matrix, the held fingers colliding like every link, and the hashes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "internal/collision/fcl_checker.h"
#include "internal/testing/test_robots.h"

namespace vrc::collision {
namespace {

using ::testing::AnyOf;
using ::testing::Eq;
using Reason = AllowedCollisionMatrix::Reason;

#define SKIP_WITHOUT_PANDA() \
  if (!testing::HavePanda()) GTEST_SKIP() << "no Panda at " << testing::PandaUrdfPath()

Eigen::VectorXd Ready(const model::RobotModel& robot) {
  absl::StatusOr<Eigen::VectorXd> q = robot.NamedConfiguration("ready");
  EXPECT_TRUE(q.ok()) << q.status();
  return q.ok() ? *q : Eigen::VectorXd::Zero(robot.num_positions());
}

// A 0.3 m cube around the hand at `q`.
scene::Scene BoxAtHand(const model::RobotModel& robot, const Eigen::VectorXd& q) {
  std::vector<Eigen::Isometry3d> X_WL;
  robot.CalcLinkPoses(q, &X_WL);
  scene::Object box;
  box.name = "box";
  box.geometry.shape = geometry::Box{Eigen::Vector3d(0.3, 0.3, 0.3)};
  box.geometry.X_FG = Eigen::Isometry3d::Identity();
  box.geometry.X_FG.translation() = X_WL[robot.FindLink("panda_hand")].translation();
  scene::Scene scene;
  scene.objects.push_back(std::move(box));
  return scene;
}

TEST(PandaCollisionTest, AllowedPairsAreExactlyTheSrdfs) {
  SKIP_WITHOUT_PANDA();
  absl::StatusOr<model::RobotModel> robot = testing::LoadPanda();
  ASSERT_TRUE(robot.ok()) << robot.status();
  const AllowedCollisionMatrix acm = ComputeAllowedCollisionMatrix(*robot);
  int allowed = 0;
  for (int a = 0; a < robot->num_links(); ++a) {
    for (int b = a + 1; b < robot->num_links(); ++b) allowed += acm.IsAllowed(a, b) ? 1 : 0;
  }
  EXPECT_EQ(allowed, 34);
  const auto link = [&](const char* name) { return robot->FindLink(name); };
  EXPECT_EQ(acm.reason(link("panda_link0"), link("panda_link1")), Reason::kAdjacent);
  EXPECT_EQ(acm.reason(link("panda_link2"), link("panda_link0")), Reason::kNever);
  EXPECT_EQ(acm.reason(link("panda_leftfinger"), link("panda_rightfinger")), Reason::kDefault);
  // Not listed, so checked, as MoveIt checks them: the SRDF is the whole matrix.
  EXPECT_FALSE(acm.IsAllowed(link("panda_link5"), link("panda_link7")));
  EXPECT_FALSE(acm.IsAllowed(link("panda_hand"), link("panda_link5")));
  // The checker built without an explicit matrix takes the same one.
  auto checker = FclCollisionChecker::Create(*robot, scene::Scene{});
  ASSERT_TRUE(checker.ok()) << checker.status();
  EXPECT_EQ((*checker)->collision_model_hash(), CollisionModelHash(*robot, 0.0, acm));
}

TEST(PandaCollisionTest, ReadyIsFreeAndTheHandAndFingersCollide) {
  SKIP_WITHOUT_PANDA();
  for (double finger : {0.0, 0.065}) {
    SCOPED_TRACE(finger);
    absl::StatusOr<model::RobotModel> robot = testing::LoadPanda(
        "panda_arm", {{"panda_finger_joint1", finger}, {"panda_finger_joint2", finger}});
    ASSERT_TRUE(robot.ok()) << robot.status();
    const Eigen::VectorXd ready = Ready(*robot);
    auto free_space = FclCollisionChecker::Create(*robot, scene::Scene{});
    ASSERT_TRUE(free_space.ok()) << free_space.status();
    EXPECT_TRUE(*(*free_space)->IsConfigurationFree(ready));
    absl::StatusOr<Contact> none = (*free_space)->FindContact(ready);
    ASSERT_TRUE(none.ok());
    EXPECT_EQ(none->a, "");

    auto boxed = FclCollisionChecker::Create(*robot, BoxAtHand(*robot, ready));
    ASSERT_TRUE(boxed.ok()) << boxed.status();
    EXPECT_FALSE(*(*boxed)->IsConfigurationFree(ready));
    absl::StatusOr<Contact> contact = (*boxed)->FindContact(ready);
    ASSERT_TRUE(contact.ok());
    EXPECT_THAT(contact->b, Eq("box")) << contact->a;
  }
}

TEST(PandaCollisionTest, OnlyTheHeldFingersTouchASlabBetweenThem) {
  SKIP_WITHOUT_PANDA();
  // A thin slab in the hand's y-z plane between the fingertips: the closed fingers squeeze it,
  // the fingers held open at 0.065 clear it. So held links collide, at the caller's value.
  absl::StatusOr<model::RobotModel> closed = testing::LoadPanda();
  absl::StatusOr<model::RobotModel> open = testing::LoadPanda(
      "panda_arm", {{"panda_finger_joint1", 0.065}, {"panda_finger_joint2", 0.065}});
  ASSERT_TRUE(closed.ok() && open.ok());
  const Eigen::VectorXd ready = Ready(*closed);
  std::vector<Eigen::Isometry3d> X_WL;
  closed->CalcLinkPoses(ready, &X_WL);
  const Eigen::Isometry3d& X_WL_left = X_WL[closed->FindLink("panda_leftfinger")];
  const Eigen::Isometry3d& X_WH = X_WL[closed->FindLink("panda_hand")];
  scene::Object slab;
  slab.name = "slab";
  slab.geometry.shape = geometry::Box{Eigen::Vector3d(0.01, 0.004, 0.01)};  // in the hand frame
  slab.geometry.X_FG = X_WH;
  // Between the fingertips: the left finger's origin, 4.5 cm out along the hand's z.
  slab.geometry.X_FG.translation() = X_WL_left.translation() + X_WH.linear().col(2) * 0.045;
  scene::Scene scene;
  scene.objects.push_back(slab);
  auto closed_checker = FclCollisionChecker::Create(*closed, scene);
  auto open_checker = FclCollisionChecker::Create(*open, scene);
  ASSERT_TRUE(closed_checker.ok() && open_checker.ok());
  absl::StatusOr<Contact> contact = (*closed_checker)->FindContact(ready);
  ASSERT_TRUE(contact.ok());
  EXPECT_THAT(contact->a, AnyOf(Eq("panda_leftfinger"), Eq("panda_rightfinger")));
  EXPECT_TRUE(*(*open_checker)->IsConfigurationFree(ready));
}

TEST(PandaCollisionTest, CollisionModelHashCoversHeldValuesAndGroup) {
  SKIP_WITHOUT_PANDA();
  absl::StatusOr<model::RobotModel> closed = testing::LoadPanda();
  absl::StatusOr<model::RobotModel> open =
      testing::LoadPanda("panda_arm", {{"panda_finger_joint1", 0.065}});
  ASSERT_TRUE(closed.ok() && open.ok());
  // The same arm without the SRDF: same planned joints and held values, computed matrix.
  model::LoadOptions plain_options;
  plain_options.package_paths = {testing::PandaRobotsDir()};
  plain_options.tip_link = "panda_link8";
  absl::StatusOr<model::RobotModel> plain =
      model::RobotModel::LoadUrdfFile(testing::PandaUrdfPath(), plain_options);
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_EQ(plain->num_positions(), 7);
  auto hash = [](const model::RobotModel& robot) {
    auto checker = FclCollisionChecker::Create(robot, scene::Scene{});
    EXPECT_TRUE(checker.ok()) << checker.status();
    return checker.ok() ? (*checker)->collision_model_hash() : std::string();
  };
  EXPECT_NE(hash(*closed), hash(*open));
  EXPECT_NE(hash(*closed), hash(*plain));
  EXPECT_EQ(hash(*closed), hash(*testing::LoadPanda()));
}

}  // namespace
}  // namespace vrc::collision
