#include "internal/collision/fcl_checker.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>

#include "internal/common/rng.h"

#include "internal/testing/test_robots.h"

namespace vrc::collision {
namespace {

using ::testing::HasSubstr;

model::RobotModel Planar(int links) {
  auto robot = model::RobotModel::LoadUrdfString(vrc::testing::PlanarArmUrdf(links), "/tmp");
  EXPECT_TRUE(robot.ok()) << robot.status();
  return *std::move(robot);
}

scene::Scene BoxAt(const Eigen::Vector3d& center, double edge, const std::string& name = "block") {
  scene::Scene scene;
  geometry::Geometry g{geometry::Box{Eigen::Vector3d::Constant(edge)},
                       Eigen::Isometry3d(Eigen::Translation3d(center))};
  scene.objects.push_back(scene::Object{name, g});
  return scene;
}

std::unique_ptr<FclCollisionChecker> Make(const model::RobotModel& robot, const scene::Scene& scene,
                                          FclOptions options = {}) {
  auto checker = FclCollisionChecker::Create(robot, scene, options);
  EXPECT_TRUE(checker.ok()) << checker.status();
  return *std::move(checker);
}

// The 2-link arm at q = 0 lies along x with link_2 spanning x in [0.4, 0.8].
TEST(FclCheckerTest, TouchingCollidesAndOneMillimetreApartIsFree) {
  const auto robot = Planar(2);
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(2);
  auto touching = Make(robot, BoxAt({0.8 + 0.05 - 1e-4, 0, 0}, 0.1));
  EXPECT_FALSE(*touching->IsConfigurationFree(q));
  auto apart = Make(robot, BoxAt({0.8 + 0.05 + 1e-3, 0, 0}, 0.1));
  EXPECT_TRUE(*apart->IsConfigurationFree(q));
}

// Two TwoLinkArms (link_1 along x over [0, 0.4], link_2 over [0.4, 0.8] at q = 0, 0.05 m square)
// side by side, the second shifted along x: link_2 of the first against link_1 of the second.
TEST(FclCheckerTest, RobotPairContactNamesTheLinksAndPaddingGrowsBoth) {
  const model::RobotModel arm = vrc::testing::TwoLinkArm();
  std::vector<Eigen::Isometry3d> X_WL_a, X_WL_b;
  arm.CalcLinkPoses(Eigen::Vector2d(0, 0), &X_WL_a);
  const auto shifted = [&](double x) {
    arm.CalcLinkPoses(Eigen::Vector2d(0, 0), &X_WL_b);
    for (Eigen::Isometry3d& X : X_WL_b) X.translation().x() += x;
  };
  shifted(0.79);  // the second's link_1 starts 1 cm before the first's link_2 ends
  const std::optional<RobotPairContact> contact =
      FindRobotPairContact(arm, X_WL_a, arm, X_WL_b, 0.0);
  ASSERT_TRUE(contact.has_value());
  EXPECT_EQ(arm.link(contact->link_a).name, "link_2");
  EXPECT_EQ(arm.link(contact->link_b).name, "link_1");
  shifted(0.81);  // 1 cm apart
  EXPECT_FALSE(FindRobotPairContact(arm, X_WL_a, arm, X_WL_b, 0.0).has_value());
  EXPECT_TRUE(FindRobotPairContact(arm, X_WL_a, arm, X_WL_b, 0.006).has_value());
}

TEST(FclCheckerTest, PaddingGrowsTheRobot) {
  const auto robot = Planar(2);
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(2);
  FclOptions options;
  options.padding_m = 2e-3;
  auto padded = Make(robot, BoxAt({0.8 + 0.05 + 1e-3, 0, 0}, 0.1), options);
  EXPECT_FALSE(*padded->IsConfigurationFree(q));
  auto unpadded = Make(robot, BoxAt({0.8 + 0.05 + 1e-3, 0, 0}, 0.1));
  EXPECT_NE(padded->checker_hash(), unpadded->checker_hash());
}

// Checkers of one robot share its link geometry (built once per robot content and padding), so
// the cache must tell robots and paddings apart: alternate between them and check each verdict.
TEST(FclCheckerTest, SharedRobotGeometryIsKeyedByContentAndPadding) {
  const auto two = Planar(2);
  const auto three = Planar(3);
  const scene::Scene scene = BoxAt({0.8 + 0.05 + 1e-3, 0, 0}, 0.1);
  FclOptions padded;
  padded.padding_m = 2e-3;
  for (int round = 0; round < 2; ++round) {
    // At q = 0 the 2-link arm ends 1 mm short of the box, the 3-link arm reaches through it.
    EXPECT_TRUE(*Make(two, scene)->IsConfigurationFree(Eigen::VectorXd::Zero(2)));
    EXPECT_FALSE(*Make(two, scene, padded)->IsConfigurationFree(Eigen::VectorXd::Zero(2)));
    EXPECT_FALSE(*Make(three, scene)->IsConfigurationFree(Eigen::VectorXd::Zero(3)));
    EXPECT_TRUE(*Make(two, scene)->IsConfigurationFree(Eigen::VectorXd::Zero(2)));
  }
}

TEST(FclCheckerTest, ContactNamesLinkAndObject) {
  const auto robot = Planar(2);
  auto checker = Make(robot, BoxAt({0.6, 0, 0}, 0.1, "pillar"));
  auto contact = checker->FindContact(Eigen::VectorXd::Zero(2));
  ASSERT_TRUE(contact.ok());
  EXPECT_EQ(contact->a, "link_2");
  EXPECT_EQ(contact->b, "pillar");
  auto none = checker->FindContact(Eigen::Vector2d(1.5, 0));
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->a.empty());
}

TEST(FclCheckerTest, SelfCollisionBetweenNonAdjacentLinks) {
  const auto robot = Planar(3);
  auto checker = Make(robot, scene::Scene{});
  // Folded so that link_3 crosses link_1 near x = 0.15.
  const Eigen::Vector3d folded(0, 2.5, 2.5);
  EXPECT_FALSE(*checker->IsConfigurationFree(folded));
  auto contact = checker->FindContact(folded);
  ASSERT_TRUE(contact.ok());
  EXPECT_EQ(contact->a, "link_1");
  EXPECT_EQ(contact->b, "link_3");
  EXPECT_TRUE(*checker->IsConfigurationFree(Eigen::Vector3d(0, 0.5, 0.5)));
  // Adjacent links overlap at every joint by construction and are never checked.
  EXPECT_EQ(checker->acm().reason(1, 2), AllowedCollisionMatrix::Reason::kAdjacent);
  EXPECT_FALSE(checker->acm().IsAllowed(robot.FindLink("link_1"), robot.FindLink("link_3")));
}

TEST(FclCheckerTest, AcmIsDeterministicAndFindsNeverCollidingPairs) {
  const auto robot = Planar(3);
  const AllowedCollisionMatrix a = ComputeAllowedCollisionMatrix(robot);
  const AllowedCollisionMatrix b = ComputeAllowedCollisionMatrix(robot);
  for (int i = 0; i < robot.num_links(); ++i) {
    for (int j = 0; j < robot.num_links(); ++j) EXPECT_EQ(a.reason(i, j), b.reason(i, j));
  }
  // base_link has no geometry, so nothing of it is ever in contact.
  EXPECT_TRUE(a.IsAllowed(robot.FindLink("base_link"), robot.FindLink("link_3")));
}

TEST(FclCheckerTest, BatchAndFirstFreeAgreeWithSingleChecks) {
  const auto robot = Planar(2);
  auto checker = Make(robot, BoxAt({0.6, 0, 0}, 0.1));
  Eigen::MatrixXd batch(2, 4);
  batch.col(0) << 0, 0;     // collides
  batch.col(1) << 0.01, 0;  // collides
  batch.col(2) << 1.0, 0;   // free
  batch.col(3) << -1.0, 0;  // free
  auto verdicts = checker->AreConfigurationsFree(batch);
  ASSERT_TRUE(verdicts.ok());
  EXPECT_THAT(*verdicts, ::testing::ElementsAre(false, false, true, true));
  const uint64_t before = checker->stats().configurations;
  auto first = checker->FirstFreeConfiguration(batch);
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(*first, 2);
  EXPECT_EQ(checker->stats().configurations - before, 3u) << "stops at the first free column";
  Eigen::MatrixXd none(2, 2);
  none << 0, 0.01, 0, 0;
  EXPECT_EQ(*checker->FirstFreeConfiguration(none), -1);
}

TEST(FclCheckerTest, MotionThroughObstacleIsNotFreeWhileEndsAre) {
  const auto robot = Planar(2);
  auto checker = Make(robot, BoxAt({0.6, 0, 0}, 0.1));
  const Eigen::Vector2d a(-0.6, 0), b(0.6, 0);
  EXPECT_TRUE(*checker->IsConfigurationFree(a));
  EXPECT_TRUE(*checker->IsConfigurationFree(b));
  EXPECT_FALSE(*checker->IsMotionFree(a, b, 0.01));
  EXPECT_TRUE(*checker->IsMotionFree(b, Eigen::Vector2d(1.2, 0), 0.01));
}

// Columns: in collision, free but reached through the pillar from a, free with a free motion.
TEST(FclCheckerTest, FirstFreeWithMotionSkipsAColumnWhoseMotionCollides) {
  const auto robot = Planar(2);
  auto checker = Make(robot, BoxAt({0.6, 0, 0}, 0.1));
  const Eigen::Vector2d a(-0.6, 0);
  Eigen::MatrixXd batch(2, 3);  // columns (0, 0), (0.6, 0), (-0.7, 0)
  batch << 0, 0.6, -0.7, 0, 0, 0;
  ASSERT_FALSE(*checker->IsConfigurationFree(batch.col(0)));
  const uint64_t before = checker->stats().configurations;
  std::vector<int> blocked = {7};
  absl::StatusOr<int> found = checker->FirstFreeConfigurationWithMotion(a, batch, 0.01, &blocked);
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_EQ(*found, 2);
  EXPECT_EQ(blocked, std::vector<int>{1});
  // Sequential semantics: columns 0 and 1, the motion to column 1 up to its first contact, then
  // column 2 and its whole motion (10 samples of 0.01 rad).
  const uint64_t motion_to_1 = [&] {
    auto probe = checker->Clone();
    (void)*probe->IsMotionFree(a, batch.col(1), 0.01);
    return probe->stats().configurations;
  }();
  EXPECT_EQ(checker->stats().configurations - before, 2 + motion_to_1 + 1 + 10);
  Eigen::MatrixXd none = batch.leftCols(2);
  EXPECT_EQ(*checker->FirstFreeConfigurationWithMotion(a, none, 0.01, &blocked), -1);
  EXPECT_EQ(blocked, std::vector<int>{1});
}

TEST(FclCheckerTest, PaperVariantsAgree) {
  const auto robot = Planar(3);
  auto checker = Make(robot, BoxAt({0.6, 0.2, 0}, 0.1));
  Rng rng(7);
  std::vector<Eigen::Isometry3d> X_WL;
  int collisions = 0;
  for (int k = 0; k < 300; ++k) {
    Eigen::VectorXd q(3);
    for (int j = 0; j < 3; ++j) q[j] = rng.Uniform(-3, 3);
    robot.CalcLinkPoses(q, &X_WL);
    const bool by_angles = *checker->IsConfigurationFree(q);
    const bool by_arm = *checker->AreLinkPosesFree(X_WL);
    EXPECT_EQ(by_angles, by_arm) << q.transpose();
    bool world_free = true;
    for (int i = 0; i < robot.num_links(); ++i) world_free &= *checker->IsLinkPoseFree(i, X_WL[i]);
    if (world_free != by_angles) {
      // Only self-collision may separate them: Service_links checks the workspace alone.
      EXPECT_TRUE(world_free);
      EXPECT_FALSE(by_angles);
    }
    collisions += by_angles ? 0 : 1;
  }
  EXPECT_GT(collisions, 10);
  EXPECT_LT(collisions, 290);
}

TEST(FclCheckerTest, CloneSharesGeometryAndAnswersTheSame) {
  const auto robot = Planar(2);
  auto checker = Make(robot, BoxAt({0.6, 0, 0}, 0.1));
  auto clone = checker->Clone();
  EXPECT_EQ(clone->checker_hash(), checker->checker_hash());
  for (double q1 = -1; q1 <= 1; q1 += 0.05) {
    const Eigen::Vector2d q(q1, 0.3);
    EXPECT_EQ(*clone->IsConfigurationFree(q), *checker->IsConfigurationFree(q));
  }
}

// The checker tries the pair (and the two primitives) that touched last time first. That may only
// change the order of the tests, never a verdict: a checker that has walked through many nearby
// configurations must answer each one as a fresh checker does. Box, sphere and cylinder obstacles
// and a folding arm cover every kind of pair the shortcut handles (triangle against each
// primitive, triangle against triangle).
TEST(FclCheckerTest, HistoryNeverChangesAVerdict) {
  const auto robot = Planar(4);
  scene::Scene scene = BoxAt({0.7, 0.35, 0}, 0.2, "box");
  scene.objects.push_back(scene::Object{
      "ball", geometry::Geometry{geometry::Sphere{0.12},
                                 Eigen::Isometry3d(Eigen::Translation3d(-0.5, 0.35, 0))}});
  scene.objects.push_back(scene::Object{
      "post", geometry::Geometry{geometry::Cylinder{0.08, 0.5},
                                 Eigen::Isometry3d(Eigen::Translation3d(0.15, -0.45, 0))}});
  auto walker = Make(robot, scene);
  Rng rng(11);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(4);
  int colliding = 0, free = 0;
  std::set<std::string> touched;
  for (int i = 0; i < 3000; ++i) {
    for (int j = 0; j < 4; ++j) q[j] = std::clamp(q[j] + rng.Uniform(-0.08, 0.08), -3.0, 3.0);
    auto fresh = walker->Clone();
    const bool expected = *fresh->IsConfigurationFree(q);
    ASSERT_EQ(*walker->IsConfigurationFree(q), expected) << "step " << i << " q " << q.transpose();
    if (expected) {
      ++free;
    } else {
      ++colliding;
      touched.insert(fresh->FindContact(q)->b);
    }
  }
  // The walk must exercise both verdicts and every obstacle, else it proves nothing.
  EXPECT_GT(colliding, 300);
  EXPECT_GT(free, 300);
  for (const char* name : {"box", "ball", "post"}) EXPECT_TRUE(touched.count(name)) << name;
}

// Above 32 objects the broad phase uses FCL's tree instead of the sweep: the verdicts and the pair
// FindContact names (the first link, then the first object, in contact) must not change with it.
// The oracle tests each link against each object alone.
TEST(FclCheckerTest, LargeWorkspaceGivesTheVerdictsAndNamesOfItsPairs) {
  const auto robot = Planar(3);
  scene::Scene scene;
  std::vector<std::unique_ptr<FclCollisionChecker>> alone;
  for (int k = 0; k < 40; ++k) {
    const double angle = 2 * M_PI * k / 40, radius = 0.35 + 0.25 * (k % 3);
    const scene::Scene one = BoxAt({radius * std::cos(angle), radius * std::sin(angle), 0}, 0.05,
                                   "box" + std::to_string(k));
    scene.objects.push_back(one.objects[0]);
    alone.push_back(Make(robot, one));
  }
  auto checker = Make(robot, scene);
  Rng rng(5);
  int world_contacts = 0, free = 0;
  std::set<std::string> named;
  std::vector<Eigen::Isometry3d> X_WL;
  for (int i = 0; i < 1500; ++i) {
    Eigen::VectorXd q(3);
    for (int j = 0; j < 3; ++j) q[j] = rng.Uniform(-3.0, 3.0);
    robot.CalcLinkPoses(q, &X_WL);
    Contact expected;
    for (int link = 0; link < robot.num_links() && expected.a.empty(); ++link) {
      for (size_t k = 0; k < alone.size(); ++k) {
        if (!*alone[k]->IsLinkPoseFree(link, X_WL[link])) {
          expected = Contact{robot.link(link).name, scene.objects[k].name};
          break;
        }
      }
    }
    const Contact contact = *checker->FindContact(q);
    const bool verdict = *checker->IsConfigurationFree(q);
    if (!expected.a.empty()) {
      ++world_contacts;
      named.insert(expected.b);
      EXPECT_EQ(contact.a, expected.a) << "q " << q.transpose();
      EXPECT_EQ(contact.b, expected.b) << "q " << q.transpose();
      EXPECT_FALSE(verdict) << "q " << q.transpose();
    } else {
      const bool self_free = *checker->IsConfigurationFree(q);
      EXPECT_EQ(contact.a.empty(), self_free) << "q " << q.transpose();
      if (self_free) ++free;
    }
  }
  EXPECT_GT(world_contacts, 300);
  EXPECT_GT(free, 50);
  EXPECT_GT(named.size(), 20u);
}

TEST(FclCheckerTest, AttachedObjectCollidesWithSceneButNotItsLink) {
  const auto robot = Planar(2);
  scene::Scene scene = BoxAt({0.94, 0, 0}, 0.1, "shelf");
  auto bare = Make(robot, scene);
  EXPECT_TRUE(*bare->IsConfigurationFree(Eigen::VectorXd::Zero(2)));
  // A 0.12 m box carried at the tip of link_2 spans x in [0.78, 0.90]; the shelf starts at 0.89.
  scene.attached.push_back(
      scene::AttachedObject{"payload",
                            "link_2",
                            geometry::Geometry{geometry::Box{Eigen::Vector3d::Constant(0.12)},
                                               Eigen::Isometry3d(Eigen::Translation3d(0.44, 0, 0))},
                            {}});
  auto carrying = Make(robot, scene);
  auto contact = carrying->FindContact(Eigen::VectorXd::Zero(2));
  ASSERT_TRUE(contact.ok());
  EXPECT_EQ(contact->a, "payload");
  EXPECT_EQ(contact->b, "shelf");
  EXPECT_NE(carrying->checker_hash(), bare->checker_hash());
}

TEST(FclCheckerTest, BadInputIsInvalidArgumentNamingTheValue) {
  const auto robot = Planar(2);
  auto checker = Make(robot, scene::Scene{});
  auto wrong_size = checker->IsConfigurationFree(Eigen::Vector3d::Zero());
  EXPECT_EQ(wrong_size.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(wrong_size.status().message(), HasSubstr("has 3 joint values"));
  auto nan = checker->IsConfigurationFree(Eigen::Vector2d(0, std::nan("")));
  EXPECT_EQ(nan.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(nan.status().message(), HasSubstr("'j2'"));
  auto link = checker->IsLinkPoseFree(7, Eigen::Isometry3d::Identity());
  EXPECT_EQ(link.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(link.status().message(), HasSubstr("link index 7"));
  auto empty = checker->FirstFreeConfiguration(Eigen::MatrixXd(2, 0));
  EXPECT_EQ(empty.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(empty.status().message(), HasSubstr("empty"));
  auto step = checker->IsMotionFree(Eigen::Vector2d::Zero(), Eigen::Vector2d::Ones(), 0.0);
  EXPECT_EQ(step.status().code(), absl::StatusCode::kInvalidArgument);
  scene::Scene bad;
  bad.attached.push_back(scene::AttachedObject{"payload", "no_such_link", {}, {}});
  auto created = FclCollisionChecker::Create(robot, bad);
  EXPECT_EQ(created.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(created.status().message(), HasSubstr("no_such_link"));
  FclOptions negative;
  negative.padding_m = -1;
  EXPECT_EQ(FclCollisionChecker::Create(robot, {}, negative).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace vrc::collision
