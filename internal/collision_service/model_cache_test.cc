#include "internal/collision_service/model_cache.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <thread>
#include <vector>

#include "internal/collision/fcl_checker.h"
#include "internal/testing/test_robots.h"

namespace vrc::rpc {
namespace {

using ::testing::HasSubstr;

struct Counts {
  std::atomic<int> builds{0};
  std::atomic<int> models{-1};
  std::atomic<uint64_t> bytes{0};
  std::array<std::atomic<int>, kNumCacheEvents> events{};
  int event(CacheEvent e) const { return events[static_cast<size_t>(e)]; }
};

std::unique_ptr<ModelCache> MakeCache(Counts* counts, ModelCacheOptions options = {}) {
  options.on_build = [counts] { ++counts->builds; };
  options.on_size = [counts](int n) { counts->models = n; };
  options.on_bytes = [counts](uint64_t n) { counts->bytes = n; };
  options.on_event = [counts](CacheEvent e) { ++counts->events[static_cast<size_t>(e)]; };
  auto cache = ModelCache::Create(options);
  EXPECT_TRUE(cache.ok()) << cache.status();
  return *std::move(cache);
}

// The bundled arm as files and as a package, and the collision-model hash the planner computes.
struct Arm {
  model::RobotPackage package;
  std::string hash;
};
Arm BundledArm(double padding_m = 0) {
  const scene::Scenario scenario = testing::PickPlaceScenario();
  model::LoadOptions options;
  options.tip_link = scenario.tip_link;
  auto robot = model::RobotModel::LoadUrdfFile(scenario.robot_urdf, options);
  EXPECT_TRUE(robot.ok()) << robot.status();
  auto package = model::ReadRobotPackage(scenario.robot_urdf, options);
  EXPECT_TRUE(package.ok()) << package.status();
  return Arm{*std::move(package),
             collision::CollisionModelHash(*robot, padding_m,
                                           collision::ComputeAllowedCollisionMatrix(*robot))};
}

TEST(ModelCacheTest, PackageBuildsThePlannersModelOnceAndIsLookedUpByHash) {
  Counts counts;
  auto cache = MakeCache(&counts);
  const Arm arm = BundledArm(0.01);
  EXPECT_EQ(cache->Lookup(arm.hash), nullptr);
  auto first = cache->Insert(arm.hash, arm.package, 0.01);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ((*first)->hash, arm.hash);
  EXPECT_EQ((*first)->padding_m, 0.01);
  EXPECT_GT((*first)->triangles, 0u);
  auto again = cache->Insert(arm.hash, arm.package, 0.01);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->get(), first->get());
  EXPECT_EQ(cache->Lookup(arm.hash).get(), first->get());
  EXPECT_EQ(counts.builds, 1);
  EXPECT_EQ(counts.models, 1);
  EXPECT_EQ(counts.bytes, arm.package.ByteSize());
  // Registered without a hash: built on the caller's thread, found under the hash it builds.
  auto unnamed = cache->Insert("", arm.package, 0.01);
  ASSERT_TRUE(unnamed.ok());
  EXPECT_EQ(unnamed->get(), first->get());
}

TEST(ModelCacheTest, PandaWithSrdfHashesAsThePlannersModel) {
  if (!testing::HavePanda()) GTEST_SKIP() << "no Panda at " << testing::PandaUrdfPath();
  model::LoadOptions options;
  options.package_paths = {testing::PandaRobotsDir()};
  options.srdf_path = testing::PandaSrdfPath();
  options.group = "panda_arm";
  auto robot = model::RobotModel::LoadUrdfFile(testing::PandaUrdfPath(), options);
  ASSERT_TRUE(robot.ok()) << robot.status();
  auto package = model::ReadRobotPackage(testing::PandaUrdfPath(), options);
  ASSERT_TRUE(package.ok()) << package.status();
  const std::string hash =
      collision::CollisionModelHash(*robot, 0, collision::ComputeAllowedCollisionMatrix(*robot));
  Counts counts;
  auto cache = MakeCache(&counts);
  auto model = cache->Insert(hash, *package, 0);
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ((*model)->hash, hash);
  EXPECT_EQ((*model)->robot->name(), "panda");
}

TEST(ModelCacheTest, BadPackagesAreRefusedAndNothingIsCached) {
  Counts counts;
  ModelCacheOptions options;
  options.max_model_triangles = 1000000;
  auto cache = MakeCache(&counts, options);
  const Arm arm = BundledArm();

  // Bytes that build another model than the one named (here: another padding).
  auto other = cache->Insert(arm.hash, arm.package, 0.02);
  EXPECT_EQ(other.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(other.status().message(), HasSubstr(absl::StrCat(", not model_hash ", arm.hash)));
  EXPECT_THAT(other.status().message(), HasSubstr("'powercube6.urdf' builds model "));

  model::RobotPackage bad = arm.package;
  bad.urdf_xml = "<robot name='x'><link name='a'>";
  auto unparsed = cache->Insert(arm.hash, bad, 0);
  EXPECT_EQ(unparsed.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(unparsed.status().message(),
              HasSubstr("model package does not build: powercube6.urdf: malformed URDF"));

  model::RobotPackage missing = arm.package;
  missing.meshes.erase(missing.meshes.begin());
  auto no_mesh = cache->Insert(arm.hash, missing, 0);
  EXPECT_EQ(no_mesh.status().code(), absl::StatusCode::kInvalidArgument);  // not NOT_FOUND
  EXPECT_THAT(no_mesh.status().message(), HasSubstr("is not in the package's meshes"));

  EXPECT_EQ(cache->Insert(arm.hash, arm.package, -1).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(cache->size(), 0);
  EXPECT_EQ(cache->Lookup(arm.hash), nullptr);
}

TEST(ModelCacheTest, BoundsAreResourceExhaustedNamingTheBound) {
  const Arm arm = BundledArm();
  {
    Counts counts;
    ModelCacheOptions options;
    options.max_model_bytes = 1000;
    auto cache = MakeCache(&counts, options);
    auto big = cache->Insert(arm.hash, arm.package, 0);
    EXPECT_EQ(big.status().code(), absl::StatusCode::kResourceExhausted);
    EXPECT_THAT(big.status().message(), HasSubstr("over the bound max_model_bytes = 1000"));
    EXPECT_EQ(counts.builds, 0);  // refused before anything was built
    EXPECT_EQ(counts.event(CacheEvent::kRefusedBytes), 1);
    EXPECT_EQ(cache->size(), 0);
  }
  {
    Counts counts;
    ModelCacheOptions options;
    options.max_model_triangles = 100;
    auto cache = MakeCache(&counts, options);
    auto big = cache->Insert(arm.hash, arm.package, 0);
    EXPECT_EQ(big.status().code(), absl::StatusCode::kResourceExhausted);
    EXPECT_THAT(big.status().message(), HasSubstr("over the bound max_model_triangles = 100"));
    EXPECT_EQ(counts.event(CacheEvent::kRefusedTriangles), 1);
    EXPECT_EQ(cache->size(), 0);
  }
}

TEST(ModelCacheTest, ConcurrentInsertsShareOneBuild) {
  Counts counts;
  auto cache = MakeCache(&counts);
  const Arm arm = BundledArm();
  std::vector<const CachedModel*> got(6, nullptr);
  std::vector<std::thread> threads;
  for (size_t i = 0; i < got.size(); ++i) {
    threads.emplace_back([&, i] {
      auto model = cache->Insert(arm.hash, arm.package, 0);
      EXPECT_TRUE(model.ok()) << model.status();
      if (model.ok()) got[i] = model->get();
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(counts.builds, 1);
  for (const CachedModel* m : got) EXPECT_EQ(m, got[0]);
}

TEST(ModelCacheTest, LeastRecentlyUsedGoesForTheBytesAndPinnedStays) {
  Counts counts;
  const Arm a = BundledArm(0), b = BundledArm(0.01);
  ModelCacheOptions options;
  options.max_bytes = a.package.ByteSize() + a.package.ByteSize() / 2;  // room for one
  options.max_model_bytes = options.max_bytes;
  auto cache = MakeCache(&counts, options);
  auto robot = model::RobotModel::LoadPackage(a.package);
  ASSERT_TRUE(robot.ok());
  auto pinned = MakeCachedModel(std::make_shared<const model::RobotModel>(*robot), 0.05);
  ASSERT_TRUE(pinned.ok());
  cache->Pin(*pinned);
  EXPECT_EQ(cache->pinned().get(), pinned->get());
  EXPECT_EQ(cache->Lookup((*pinned)->hash).get(), pinned->get());

  ASSERT_TRUE(cache->Insert(a.hash, a.package, 0).ok());
  ASSERT_TRUE(cache->Insert(b.hash, b.package, 0.01).ok());
  EXPECT_EQ(cache->Lookup(a.hash), nullptr);  // dropped for the bytes
  EXPECT_NE(cache->Lookup(b.hash), nullptr);
  EXPECT_EQ(counts.event(CacheEvent::kEvictedBytes), 1);
  EXPECT_NE(cache->Lookup((*pinned)->hash), nullptr);
  EXPECT_EQ(cache->size(), 2);  // b and the pinned one
  EXPECT_EQ(counts.models, 2);
  EXPECT_EQ(cache->bytes(), b.package.ByteSize());
}

}  // namespace
}  // namespace vrc::rpc
