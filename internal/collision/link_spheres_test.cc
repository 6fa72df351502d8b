#include "internal/collision/link_spheres.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/rng.h"
#include "internal/scene/moveit_scene.h"
#include "internal/testing/test_robots.h"

namespace vrc::collision {
namespace {

const std::string kRobotsDir = std::string(VRC_SOURCE_DIR) + "/../shared/robots";
const std::string kMbmDir =
    std::string(VRC_SOURCE_DIR) + "/../shared/benchmarks/motionbenchmaker/panda";

// The Panda arm with its hand (fingers held at 0), or null when the shared folder is absent.
std::unique_ptr<model::RobotModel> Panda() {
  const std::string urdf = kRobotsDir + "/moveit_resources_panda_description/urdf/panda.urdf";
  if (!std::filesystem::exists(urdf)) return nullptr;
  model::LoadOptions options;
  options.package_paths = {kRobotsDir};
  options.tip_link = "panda_link8";
  absl::StatusOr<model::RobotModel> panda = model::RobotModel::LoadUrdfFile(urdf, options);
  EXPECT_TRUE(panda.ok()) << panda.status();
  if (!panda.ok()) return nullptr;
  return std::make_unique<model::RobotModel>(*std::move(panda));
}

bool Holds(const SphereSet& set, const Eigen::Vector3d& p_L) {
  if ((p_L - set.bound.center).norm() > set.bound.radius) return false;
  return std::any_of(set.spheres.begin(), set.spheres.end(),
                     [&](const BoundingSphere& s) { return (p_L - s.center).norm() <= s.radius; });
}

// Points that must lie in the spheres of a (padded) shape placed at X_LG: every mesh vertex and
// random points on every triangle (the spheres must hold the triangles, not only their corners),
// and the corners and random points of a primitive's solid. Returns how many were checked.
int ExpectContained(const geometry::Shape& shape, const Eigen::Isometry3d& X_LG,
                    const SphereSet& set, const std::string& what, Rng* rng) {
  int checked = 0, outside = 0;
  const auto check = [&](const Eigen::Vector3d& p_G) {
    ++checked;
    if (!Holds(set, X_LG * p_G) && ++outside <= 3) {
      ADD_FAILURE() << what << ": point " << p_G.transpose() << " (shape frame) is in no sphere";
    }
  };
  if (const auto* m = std::get_if<geometry::Mesh>(&shape)) {
    for (const Eigen::Vector3d& v : m->mesh->vertices) check(v);
    for (const Eigen::Vector3i& t : m->mesh->triangles) {
      double a = rng->Uniform(0, 1), b = rng->Uniform(0, 1);
      if (a + b > 1) a = 1 - a, b = 1 - b;
      const auto& v = m->mesh->vertices;
      check(v[t[0]] + a * (v[t[1]] - v[t[0]]) + b * (v[t[2]] - v[t[0]]));
    }
  } else if (const auto* box = std::get_if<geometry::Box>(&shape)) {
    for (int c = 0; c < 8; ++c) {
      check(0.5 * Eigen::Vector3d((c & 1 ? 1 : -1) * box->size.x(),
                                  (c & 2 ? 1 : -1) * box->size.y(),
                                  (c & 4 ? 1 : -1) * box->size.z()));
    }
  } else if (const auto* cylinder = std::get_if<geometry::Cylinder>(&shape)) {
    for (int k = 0; k < 64; ++k) {
      const double angle = 2 * M_PI * k / 64;
      const double z =
          (k % 2 ? 0.5 : -0.5) * cylinder->length * (k % 4 < 2 ? 1 : rng->Uniform(0, 1));
      check(Eigen::Vector3d(cylinder->radius * std::cos(angle), cylinder->radius * std::sin(angle),
                            z));
    }
  } else if (const auto* sphere = std::get_if<geometry::Sphere>(&shape)) {
    for (int k = 0; k < 64; ++k) {
      check(sphere->radius *
            Eigen::Vector3d(rng->Uniform(-1, 1), rng->Uniform(-1, 1), rng->Uniform(-1, 1))
                .normalized());
    }
  }
  EXPECT_EQ(outside, 0) << what;
  return checked;
}

// Every body of the robot (padded as the checker pads it) lies in its spheres; and the spheres
// stay few and tight: fewer than 10 per body, and their union not much larger than the shape.
void ExpectRobotContained(const model::RobotModel& robot, double padding_m) {
  const SphereModel model = BuildSphereModel(robot, scene::Scene{}, padding_m);
  Rng rng(3);
  size_t body = 0;
  int checked = 0;
  for (int i = 0; i < robot.num_links(); ++i) {
    for (const geometry::Geometry& g : robot.link(i).collision) {
      ASSERT_LT(body, model.bodies.size());
      EXPECT_EQ(model.bodies[body].link, i);
      EXPECT_LE(model.bodies[body].spheres.spheres.size(), 8u);
      checked +=
          ExpectContained(geometry::Padded(g.shape, padding_m), g.X_FG, model.bodies[body].spheres,
                          absl::StrCat(robot.link(i).name, " padding ", padding_m), &rng);
      ++body;
    }
  }
  EXPECT_EQ(body, model.bodies.size());
  EXPECT_GT(checked, 1000);
}

TEST(LinkSpheresTest, SpheresContainEveryMeshOfTheBundledRobot) {
  const scene::Scenario scenario = vrc::testing::PickPlaceScenario();
  const auto robot = vrc::testing::PickPlaceRobot(scenario);
  ExpectRobotContained(*robot, 0.0);
  ExpectRobotContained(*robot, 0.01);
}

TEST(LinkSpheresTest, SpheresContainEveryMeshOfThePanda) {
  const auto panda = Panda();
  if (panda == nullptr) GTEST_SKIP() << "no Panda in " << kRobotsDir;
  ExpectRobotContained(*panda, 0.0);
  ExpectRobotContained(*panda, 0.005);
}

TEST(LinkSpheresTest, PrimitivesAreContainedAndLongOnesSplit) {
  Rng rng(5);
  const Eigen::Isometry3d X_LG =
      geometry::PoseFromXyzRpy(Eigen::Vector3d(0.1, -0.2, 0.3), Eigen::Vector3d(0.3, -0.5, 1.1));
  const geometry::Shape rod = geometry::Box{Eigen::Vector3d(0.05, 0.8, 0.05)};
  const SphereSet rod_set = BoundShape(rod, X_LG);
  EXPECT_GT(rod_set.spheres.size(), 4u);  // one sphere would hold 30 times the rod's volume
  ExpectContained(rod, X_LG, rod_set, "rod", &rng);
  const geometry::Shape cube = geometry::Box{Eigen::Vector3d(0.2, 0.2, 0.2)};
  EXPECT_EQ(BoundShape(cube, X_LG).spheres.size(), 1u);
  ExpectContained(cube, X_LG, BoundShape(cube, X_LG), "cube", &rng);
  const geometry::Shape post = geometry::Cylinder{0.02, 0.5};
  ExpectContained(post, X_LG, BoundShape(post, X_LG), "post", &rng);
  const geometry::Shape ball = geometry::Sphere{0.07};
  ExpectContained(ball, X_LG, BoundShape(ball, X_LG), "ball", &rng);
  // A mesh of two long triangles (a thin plate): the triangles are cut for bounding, so several
  // small spheres hold it, not one around the whole plate.
  auto plate = std::make_shared<geometry::TriangleMesh>();
  plate->vertices = {{0, 0, 0}, {1, 0, 0}, {1, 0.02, 0}, {0, 0.02, 0}};
  plate->triangles = {{0, 1, 2}, {0, 2, 3}};
  const geometry::Shape plate_shape = geometry::Mesh{"plate", plate};
  const SphereSet plate_set = BoundShape(plate_shape, X_LG);
  EXPECT_EQ(plate_set.spheres.size(), 8u);
  ExpectContained(plate_shape, X_LG, plate_set, "plate", &rng);
}

TEST(LinkSpheresTest, DistanceToBoundIsExact) {
  const Eigen::Isometry3d X_WB(Eigen::Translation3d(1, 2, 3) *
                               Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  // Box 0.2 x 0.4 x 0.6 turned 90 degrees about z: its x half extent 0.1 lies along world y.
  const ObstacleBound box = BoundObstacle(geometry::Box{Eigen::Vector3d(0.2, 0.4, 0.6)}, X_WB);
  EXPECT_NEAR(DistanceToBound(box, Eigen::Vector3d(1, 2.5, 3)), 0.4, 1e-12);
  EXPECT_NEAR(DistanceToBound(box, Eigen::Vector3d(1.5, 2, 3)), 0.3, 1e-12);
  EXPECT_NEAR(DistanceToBound(box, Eigen::Vector3d(1.2 + 0.3, 2.1 + 0.4, 3)), 0.5, 1e-12);
  EXPECT_EQ(DistanceToBound(box, Eigen::Vector3d(1, 2, 3)), 0.0);
  const ObstacleBound cylinder = BoundObstacle(geometry::Cylinder{0.1, 0.4}, X_WB);
  EXPECT_NEAR(DistanceToBound(cylinder, Eigen::Vector3d(1.5, 2, 3)), 0.4, 1e-12);
  EXPECT_NEAR(DistanceToBound(cylinder, Eigen::Vector3d(1, 2, 3.5)), 0.3, 1e-12);
  EXPECT_NEAR(DistanceToBound(cylinder, Eigen::Vector3d(1.4, 2, 3.6)), 0.5, 1e-12);
  const ObstacleBound sphere = BoundObstacle(geometry::Sphere{0.25}, X_WB);
  EXPECT_NEAR(DistanceToBound(sphere, Eigen::Vector3d(1, 3, 3)), 0.75, 1e-12);
  // A mesh is bounded by the box of its vertices in its own frame.
  auto mesh = std::make_shared<geometry::TriangleMesh>();
  mesh->vertices = {{0.1, 0.1, 0.1}, {0.3, 0.1, 0.1}, {0.1, 0.5, 0.2}};
  mesh->triangles = {{0, 1, 2}};
  const ObstacleBound mesh_box = BoundObstacle(geometry::Mesh{"m", mesh}, X_WB);
  for (const Eigen::Vector3d& v : mesh->vertices)
    EXPECT_EQ(DistanceToBound(mesh_box, X_WB * v), 0.0);
  EXPECT_NEAR(DistanceToBound(mesh_box, X_WB * Eigen::Vector3d(0.2, 0.3, 1.2)), 1.0, 1e-9);
}

std::unique_ptr<FclCollisionChecker> Make(const model::RobotModel& robot, const scene::Scene& scene,
                                          bool prefilter,
                                          const std::optional<AllowedCollisionMatrix>& acm,
                                          double padding_m = 0.0) {
  FclOptions options;
  options.padding_m = padding_m;
  options.acm = acm;
  options.sphere_prefilter = prefilter;
  auto checker = FclCollisionChecker::Create(robot, scene, options);
  EXPECT_TRUE(checker.ok()) << checker.status();
  return *std::move(checker);
}

struct Tally {
  int free = 0;
  int colliding = 0;
  int free_decided_by_spheres = 0;  // free queries in which no exact test ran
};

// Walks `samples` configurations (uniform in the limits, and every other one a small step from the
// previous one, which lands near contacts) and compares the checker with the prefilter against one
// without: verdicts, FindContact where in collision, and every 10th configuration the link-pose
// entry points. Both keep their own history.
Tally ExpectSameVerdicts(const model::RobotModel& robot, const scene::Scene& scene,
                         const std::optional<AllowedCollisionMatrix>& acm, int samples,
                         double padding_m = 0.0) {
  auto exact = Make(robot, scene, false, acm, padding_m);
  auto fast = Make(robot, scene, true, acm, padding_m);
  EXPECT_EQ(exact->checker_hash(), fast->checker_hash());
  Rng rng(7);
  const int dof = robot.num_positions();
  Eigen::VectorXd q(dof);
  Tally tally;
  for (int i = 0; i < samples; ++i) {
    for (int j = 0; j < dof; ++j) {
      const model::JointLimits& l = robot.limits()[j];
      q[j] = i % 2 == 0 ? rng.Uniform(l.lower, l.upper)
                        : std::clamp(q[j] + rng.Uniform(-0.05, 0.05), l.lower, l.upper);
    }
    const SpherePrefilterStats before = fast->sphere_prefilter_stats();
    const bool verdict = *exact->IsConfigurationFree(q);
    EXPECT_EQ(*fast->IsConfigurationFree(q), verdict) << "sample " << i << " q " << q.transpose();
    const SpherePrefilterStats after = fast->sphere_prefilter_stats();
    if (verdict) {
      ++tally.free;
      const uint64_t asked =
          after.world_asked + after.self_asked - before.world_asked - before.self_asked;
      const uint64_t proven = after.world_proven_free + after.self_proven_free -
                              before.world_proven_free - before.self_proven_free;
      if (asked == proven) ++tally.free_decided_by_spheres;
    } else {
      ++tally.colliding;
      const Contact expected = *exact->FindContact(q);
      const Contact contact = *fast->FindContact(q);
      EXPECT_EQ(contact.a, expected.a) << "sample " << i;
      EXPECT_EQ(contact.b, expected.b) << "sample " << i;
    }
    if (i % 10 == 0) {
      // The paper's link-pose entry points: the same prefilter on caller-given poses.
      std::vector<Eigen::Isometry3d> X_WL;
      robot.CalcLinkPoses(q, &X_WL);
      EXPECT_EQ(*fast->AreLinkPosesFree(X_WL), *exact->AreLinkPosesFree(X_WL)) << "sample " << i;
      for (int link = 0; link < robot.num_links(); ++link) {
        EXPECT_EQ(*fast->IsLinkPoseFree(link, X_WL[link]), *exact->IsLinkPoseFree(link, X_WL[link]))
            << "sample " << i << " link " << link;
      }
    }
    if (::testing::Test::HasFailure()) break;
  }
  const SpherePrefilterStats s = fast->sphere_prefilter_stats();
  std::cout << "free " << tally.free << " colliding " << tally.colliding
            << " free decided by spheres " << tally.free_decided_by_spheres
            << "; exact tests skipped: world " << s.world_proven_free << " / " << s.world_asked
            << ", self " << s.self_proven_free << " / " << s.self_asked << "\n";
  return tally;
}

TEST(SpherePrefilterTest, SameVerdictsOnPickPlace) {
  const scene::Scenario scenario = vrc::testing::PickPlaceScenario();
  const auto robot = vrc::testing::PickPlaceRobot(scenario);
  const Tally tally = ExpectSameVerdicts(*robot, scenario.scene, std::nullopt, 20000);
  EXPECT_GT(tally.free, 2000);
  EXPECT_GT(tally.colliding, 2000);
  EXPECT_GT(tally.free_decided_by_spheres, tally.free / 2);
}

// Every self pair that is not adjacent or always in contact checked (none allowed as "never"),
// and padding; the scenario carries a box (an attached object) in both tests.
TEST(SpherePrefilterTest, SameVerdictsWithSelfPairsAndPadding) {
  const scene::Scenario scenario = vrc::testing::PickPlaceScenario();
  ASSERT_FALSE(scenario.scene.attached.empty());
  const auto robot = vrc::testing::PickPlaceRobot(scenario);
  const scene::Scene& scene = scenario.scene;
  const AllowedCollisionMatrix acm = ComputeAllowedCollisionMatrix(
      *robot, AcmOptions{/*num_samples=*/300, /*seed=*/1, /*disable_never_colliding=*/false});
  const Tally tally = ExpectSameVerdicts(*robot, scene, acm, 6000, /*padding_m=*/0.01);
  EXPECT_GT(tally.free, 500);
  EXPECT_GT(tally.colliding, 500);
}

// MotionBenchMaker's scenes read with the MoveIt scene parser, and a hand-built one of boxes and
// cylinders around the Panda.
TEST(SpherePrefilterTest, SameVerdictsOnPandaScenes) {
  const auto panda = Panda();
  if (panda == nullptr) GTEST_SKIP() << "no Panda in " << kRobotsDir;
  std::vector<std::pair<std::string, scene::Scene>> scenes;
  for (const char* family : {"box", "bookshelf_small"}) {
    const std::string path = kMbmDir + "/" + family + "/scene0001.yaml";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "no MotionBenchMaker scene " << path;
    absl::StatusOr<scene::MoveItScene> scene = scene::LoadMoveItSceneFile(path);
    ASSERT_TRUE(scene.ok()) << scene.status();
    scenes.emplace_back(family, scene->scene);
  }
  scene::Scene by_hand;
  const auto add = [&](const std::string& name, geometry::Shape shape, Eigen::Vector3d p) {
    by_hand.objects.push_back(scene::Object{
        name, geometry::Geometry{std::move(shape), Eigen::Isometry3d(Eigen::Translation3d(p))}});
  };
  add("table", geometry::Box{Eigen::Vector3d(0.8, 1.2, 0.05)}, {0.6, 0, 0.2});
  add("wall", geometry::Box{Eigen::Vector3d(0.05, 1.2, 0.8)}, {0.9, 0, 0.6});
  add("post", geometry::Cylinder{0.04, 0.6}, {0.45, 0.3, 0.5});
  add("ball", geometry::Sphere{0.08}, {0.4, -0.35, 0.45});
  scenes.emplace_back("by hand", by_hand);
  const AllowedCollisionMatrix acm = ComputeAllowedCollisionMatrix(*panda);
  for (const auto& [name, scene] : scenes) {
    SCOPED_TRACE(name);
    const Tally tally = ExpectSameVerdicts(*panda, scene, acm, 20000);
    EXPECT_GT(tally.free, 1000);
    EXPECT_GT(tally.colliding, 1000);
    EXPECT_GT(tally.free_decided_by_spheres, tally.free / 2);
  }
}

}  // namespace
}  // namespace vrc::collision
