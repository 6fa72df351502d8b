#include "internal/collision_service/scene_cache.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

#include "internal/collision/allowed_collision_matrix.h"
#include "internal/testing/test_robots.h"

namespace vrc::rpc {
namespace {

using ::testing::HasSubstr;

std::shared_ptr<const model::RobotModel> Arm() {
  auto robot = model::RobotModel::LoadUrdfString(vrc::testing::PlanarArmUrdf(3), "/tmp");
  EXPECT_TRUE(robot.ok()) << robot.status();
  return std::make_shared<const model::RobotModel>(*std::move(robot));
}

scene::Scene BoxAt(double x) {
  scene::Scene scene;
  geometry::Geometry g{geometry::Box{Eigen::Vector3d::Constant(0.1)},
                       Eigen::Isometry3d(Eigen::Translation3d(x, 0, 0))};
  scene.objects.push_back(scene::Object{"block", g});
  return scene;
}

struct Counts {
  std::atomic<int> builds{0};
  std::atomic<int> scenes{-1};
};

std::unique_ptr<SceneCache> MakeCache(std::shared_ptr<const model::RobotModel> robot, int capacity,
                                      Counts* counts, size_t pooled = 64) {
  collision::FclOptions fcl;
  fcl.acm = collision::ComputeAllowedCollisionMatrix(*robot);
  SceneCacheOptions options;
  options.capacity = capacity;
  options.max_pooled_checkers = pooled;
  options.on_build = [counts] { ++counts->builds; };
  options.on_size = [counts](int n) { counts->scenes = n; };
  auto cache = SceneCache::Create(robot, fcl, options);
  EXPECT_TRUE(cache.ok()) << cache.status();
  return *std::move(cache);
}

TEST(SceneCacheTest, InsertBuildsOnceAndLookupFindsTheScene) {
  Counts counts;
  auto cache = MakeCache(Arm(), 4, &counts);
  EXPECT_EQ(cache->Lookup("h1"), nullptr);
  auto first = cache->Insert("h1", BoxAt(0.8));
  ASSERT_TRUE(first.ok()) << first.status();
  auto again = cache->Insert("h1", BoxAt(0.8));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(first->get(), again->get());
  EXPECT_EQ(cache->Lookup("h1").get(), first->get());
  EXPECT_EQ(counts.builds, 1);
  EXPECT_EQ(counts.scenes, 1);
  EXPECT_EQ(cache->size(), 1);
}

TEST(SceneCacheTest, ALeaseChecksInItsSceneAndItsCheckerIsReused) {
  Counts counts;
  auto cache = MakeCache(Arm(), 4, &counts);
  auto blocked = cache->Insert("blocked", BoxAt(0.8));  // on the stretched arm's second link
  auto clear = cache->Insert("clear", BoxAt(5.0));
  ASSERT_TRUE(blocked.ok() && clear.ok());
  const Eigen::Vector3d stretched = Eigen::Vector3d::Zero();
  collision::FclCollisionChecker* first = nullptr;
  {
    SceneCache::Lease lease(*blocked);
    first = &lease.checker();
    EXPECT_EQ(lease.checker().IsConfigurationFree(stretched).value(), false);
  }
  {
    SceneCache::Lease lease(*blocked);
    EXPECT_EQ(&lease.checker(), first);  // the pooled clone, with its history
    SceneCache::Lease other(*blocked);   // a second concurrent lease clones afresh
    EXPECT_NE(&other.checker(), first);
  }
  SceneCache::Lease lease(*clear);
  EXPECT_EQ(lease.checker().IsConfigurationFree(stretched).value(), true);
}

TEST(SceneCacheTest, NoMoreThanMaxPooledCheckersAreKept) {
  Counts counts;
  auto cache = MakeCache(Arm(), 4, &counts, /*pooled=*/1);
  auto entry = cache->Insert("h", BoxAt(5.0));
  ASSERT_TRUE(entry.ok());
  collision::FclCollisionChecker* b = nullptr;
  {
    SceneCache::Lease la(*entry);
    SceneCache::Lease lb(*entry);
    b = &lb.checker();
  }  // lb returns first and is pooled; la finds the pool full and is dropped
  SceneCache::Lease l1(*entry);
  SceneCache::Lease l2(*entry);  // the pool held one checker only: l2 is a new clone
  EXPECT_EQ(&l1.checker(), b);
  EXPECT_NE(&l2.checker(), b);
}

TEST(SceneCacheTest, TheLeastRecentlyUsedSceneIsDroppedButLivesOnInItsLeases) {
  Counts counts;
  auto cache = MakeCache(Arm(), 2, &counts);
  auto a = cache->Insert("a", BoxAt(5.0));
  ASSERT_TRUE(a.ok());
  SceneCache::Lease held(*a);
  ASSERT_TRUE(cache->Insert("b", BoxAt(6.0)).ok());
  ASSERT_NE(cache->Lookup("a"), nullptr);  // a is now the most recently used
  ASSERT_TRUE(cache->Insert("c", BoxAt(7.0)).ok());
  EXPECT_EQ(cache->Lookup("b"), nullptr);  // b went
  EXPECT_NE(cache->Lookup("a"), nullptr);
  EXPECT_NE(cache->Lookup("c"), nullptr);
  EXPECT_EQ(cache->size(), 2);
  EXPECT_EQ(counts.scenes, 2);
  ASSERT_TRUE(cache->Insert("d", BoxAt(8.0)).ok());  // drops a (c was looked up after it)
  EXPECT_EQ(cache->Lookup("a"), nullptr);
  EXPECT_TRUE(held.checker().IsConfigurationFree(Eigen::Vector3d::Zero()).ok());
}

TEST(SceneCacheTest, ConcurrentInsertsOfOneNewSceneShareOneBuild) {
  Counts counts;
  auto cache = MakeCache(Arm(), 4, &counts);
  std::vector<std::thread> threads;
  std::vector<const SceneCache::Entry*> got(8, nullptr);
  for (int i = 0; i < 8; ++i) {
    threads.emplace_back([&, i] {
      auto entry = cache->Insert("same", BoxAt(0.8));
      if (entry.ok()) got[static_cast<size_t>(i)] = entry->get();
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(counts.builds, 1);
  for (const SceneCache::Entry* e : got) EXPECT_EQ(e, got[0]);
  EXPECT_NE(got[0], nullptr);
}

TEST(SceneCacheTest, AFailedBuildIsReturnedAndNothingIsCached) {
  Counts counts;
  auto cache = MakeCache(Arm(), 4, &counts);
  scene::Scene bad;
  bad.attached.push_back(
      scene::AttachedObject{"tool",
                            "no_such_link",
                            geometry::Geometry{geometry::Box{Eigen::Vector3d::Constant(0.1)},
                                               Eigen::Isometry3d::Identity()},
                            {}});
  auto entry = cache->Insert("bad", bad);
  EXPECT_EQ(entry.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(entry.status().message(), HasSubstr("unknown link 'no_such_link'"));
  EXPECT_EQ(cache->Lookup("bad"), nullptr);
  EXPECT_EQ(cache->size(), 0);
}

TEST(SceneCacheTest, ACapacityBelowOneIsRefused) {
  SceneCacheOptions options;
  options.capacity = 0;
  auto cache = SceneCache::Create(Arm(), collision::FclOptions(), options);
  EXPECT_EQ(cache.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(cache.status().message(), "scene cache capacity must be >= 1, got 0");
}

TEST(SceneCacheTest, LeaseForKeepsAStreamsLeaseWhileItsSceneStaysTheSame) {
  Counts counts;
  auto cache = MakeCache(Arm(), 4, &counts);
  auto a = cache->Insert("a", BoxAt(5.0));
  auto b = cache->Insert("b", BoxAt(6.0));
  ASSERT_TRUE(a.ok() && b.ok());
  std::unique_ptr<SceneCache::Lease> kept, own;
  collision::FclCollisionChecker& first = SceneCache::LeaseFor(*a, &kept, &own);
  EXPECT_EQ(&SceneCache::LeaseFor(*a, &kept, &own), &first);
  EXPECT_EQ(own, nullptr);
  EXPECT_EQ(kept->entry(), a->get());
  SceneCache::LeaseFor(*b, &kept, &own);
  EXPECT_EQ(kept->entry(), b->get());
  std::unique_ptr<SceneCache::Lease> unary;
  SceneCache::LeaseFor(*a, nullptr, &unary);  // a unary call: its own lease
  ASSERT_NE(unary, nullptr);
  EXPECT_EQ(unary->entry(), a->get());
}

}  // namespace
}  // namespace vrc::rpc
