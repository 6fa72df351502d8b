#include "internal/collision_service/scene_cache.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/common/rng.h"
#include "internal/testing/test_robots.h"

namespace vrc::rpc {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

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

// A mesh of `count` random triangles with no shared vertices, far from the arm: FCL's slowest
// and largest BVH per triangle.
scene::Scene RandomMesh(int count, uint64_t seed = 1) {
  auto mesh = std::make_shared<geometry::TriangleMesh>();
  Rng rng(seed);
  for (int t = 0; t < count; ++t) {
    const Eigen::Vector3d corner(rng.Uniform(10, 11), rng.Uniform(0, 1), rng.Uniform(0, 1));
    for (int k = 0; k < 3; ++k) {
      mesh->vertices.push_back(corner + Eigen::Vector3d(rng.Uniform(0, 0.01), rng.Uniform(0, 0.01),
                                                        rng.Uniform(0, 0.01)));
    }
    mesh->triangles.emplace_back(3 * t, 3 * t + 1, 3 * t + 2);
  }
  scene::Scene scene;
  scene.objects.push_back(
      scene::Object{"clutter", geometry::Geometry{geometry::Mesh{"random", mesh}, {}}});
  return scene;
}

struct Counts {
  std::atomic<int> builds{0};
  std::atomic<int> scenes{-1};
  std::atomic<uint64_t> bytes{0};
  std::array<std::atomic<int>, 7> events{};
  int event(SceneCacheEvent e) const { return events[static_cast<size_t>(e)]; }
};

std::unique_ptr<SceneCache> MakeCache(std::shared_ptr<const model::RobotModel> robot, int capacity,
                                      Counts* counts, size_t pooled = 64,
                                      SceneCacheOptions options = {}) {
  collision::FclOptions fcl;
  fcl.acm = collision::ComputeAllowedCollisionMatrix(*robot);
  options.capacity = capacity;
  options.max_pooled_checkers = pooled;
  options.on_build = [counts] { ++counts->builds; };
  options.on_size = [counts](int n) { counts->scenes = n; };
  options.on_bytes = [counts](uint64_t n) { counts->bytes = n; };
  options.on_event = [counts](SceneCacheEvent e) { ++counts->events[static_cast<size_t>(e)]; };
  auto cache = SceneCache::Create(robot, fcl, options);
  EXPECT_TRUE(cache.ok()) << cache.status();
  return *std::move(cache);
}

SceneWait WaitFor(std::chrono::milliseconds timeout) {
  SceneWait wait;
  wait.deadline = std::chrono::system_clock::now() + timeout;
  return wait;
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

TEST(SceneCacheTest, AScenePastATriangleOrByteBoundIsRefusedNamingItAndNothingIsBuilt) {
  Counts counts;
  SceneCacheOptions options;
  options.max_scene_triangles = 1000;
  options.max_scene_bytes = 8 * collision::kFclObjectBytes;
  auto cache = MakeCache(Arm(), 4, &counts, 64, options);

  auto mesh = cache->Insert("mesh", RandomMesh(1001));
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(mesh.status().message(),
            "scene has 1001 mesh triangles, over the bound max_scene_triangles = 1000");

  scene::Scene boxes;
  for (int i = 0; i < 9; ++i) boxes.objects.push_back(BoxAt(5.0 + i).objects[0]);
  auto many = cache->Insert("boxes", boxes);
  EXPECT_EQ(many.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(many.status().message(),
              AllOf(HasSubstr(absl::StrCat("estimated at ", 9 * collision::kFclObjectBytes,
                                           " bytes (9 objects, 0 triangles, 0 vertices)")),
                    HasSubstr(absl::StrCat("over the bound max_scene_bytes = ",
                                           8 * collision::kFclObjectBytes))));
  EXPECT_EQ(cache->CheckBounds(boxes).code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(cache->CheckBounds(BoxAt(5.0)).ok());

  EXPECT_EQ(counts.builds, 0);
  EXPECT_EQ(cache->size(), 0);
  EXPECT_EQ(counts.event(SceneCacheEvent::kRefusedTriangles), 1);
  EXPECT_EQ(counts.event(SceneCacheEvent::kRefusedBytes), 2);  // Insert and CheckBounds
}

TEST(SceneCacheTest, TheCacheIsBoundedInBytesLeastRecentlyUsedOut) {
  const uint64_t one = collision::EstimateFclFootprint(RandomMesh(2000)).bytes;
  ASSERT_EQ(one, 2000 * (2 * 256 + 24 + 4) + 6000 * 24 + collision::kFclObjectBytes);
  Counts counts;
  SceneCacheOptions options;
  options.max_bytes = 2 * one + one / 2;  // two such scenes, not three
  options.max_scene_bytes = one;
  auto cache = MakeCache(Arm(), 64, &counts, 64, options);
  ASSERT_TRUE(cache->Insert("a", RandomMesh(2000, 1)).ok());
  ASSERT_TRUE(cache->Insert("b", RandomMesh(2000, 2)).ok());
  EXPECT_EQ(cache->bytes(), 2 * one);
  EXPECT_EQ(counts.bytes, 2 * one);
  ASSERT_NE(cache->Lookup("a"), nullptr);  // b is now the least recently used
  ASSERT_TRUE(cache->Insert("c", RandomMesh(2000, 3)).ok());
  EXPECT_EQ(cache->Lookup("b"), nullptr);
  EXPECT_NE(cache->Lookup("a"), nullptr);
  EXPECT_NE(cache->Lookup("c"), nullptr);
  EXPECT_EQ(cache->size(), 2);
  EXPECT_EQ(cache->bytes(), 2 * one);
  EXPECT_EQ(counts.bytes, 2 * one);
  EXPECT_EQ(counts.event(SceneCacheEvent::kEvictedBytes), 1);
  EXPECT_EQ(counts.event(SceneCacheEvent::kEvictedCount), 0);
  // Small scenes fit beside them.
  ASSERT_TRUE(cache->Insert("box", BoxAt(5.0)).ok());
  EXPECT_EQ(cache->size(), 3);
}

TEST(SceneCacheTest, BoundsOutOfRangeAreRefused) {
  SceneCacheOptions options;
  options.max_scene_bytes = options.max_bytes + 1;
  auto cache = SceneCache::Create(Arm(), collision::FclOptions(), options);
  EXPECT_EQ(cache.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(cache.status().message(), HasSubstr("max_scene_bytes must be in 1..max_bytes"));
  options = SceneCacheOptions();
  options.max_scene_triangles = 0;
  EXPECT_EQ(SceneCache::Create(Arm(), collision::FclOptions(), options).status().message(),
            "max_scene_triangles must be >= 1, got 0");
}

TEST(SceneCacheTest, AWaitEndsAtItsDeadlineAndABuildNobodyWaitsForIsNotCached) {
  Counts counts;
  auto cache = MakeCache(Arm(), 4, &counts);
  const scene::Scene big = RandomMesh(150000);  // a build of a second or more
  const Clock::time_point start = Clock::now();
  auto late = cache->Insert("big", big, WaitFor(std::chrono::milliseconds(50)));
  const double waited = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_EQ(late.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_THAT(late.status().message(),
              HasSubstr("deadline exceeded while scene big (150000 triangles) was being built"));
  // Queued behind "big" and abandoned before it starts: never built.
  auto queued = cache->Insert("queued", BoxAt(6.0), WaitFor(std::chrono::milliseconds(10)));
  EXPECT_EQ(queued.status().code(), absl::StatusCode::kDeadlineExceeded);
  // One build at a time, oldest first: once this one is back, "big" has ended.
  ASSERT_TRUE(cache->Insert("after", BoxAt(5.0)).ok());
  const double total = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_LT(waited, total / 2) << "the wait did not end at its deadline";
  EXPECT_EQ(cache->Lookup("big"), nullptr);
  EXPECT_EQ(cache->Lookup("queued"), nullptr);
  EXPECT_EQ(cache->size(), 1);
  EXPECT_EQ(counts.builds, 2);  // big and after
  EXPECT_EQ(counts.event(SceneCacheEvent::kWaitDeadline), 2);
  EXPECT_EQ(counts.event(SceneCacheEvent::kBuildAbandoned), 2);
}

TEST(SceneCacheTest, ACancelledWaitEndsAndAnotherWaiterStillGetsTheSharedBuild) {
  Counts counts;
  auto cache = MakeCache(Arm(), 4, &counts);
  const scene::Scene big = RandomMesh(60000);
  std::atomic<bool> cancel{false};
  absl::StatusOr<std::shared_ptr<SceneCache::Entry>> patient, cancelled;
  std::thread patient_call([&] { patient = cache->Insert("big", big); });
  std::thread cancelled_call([&] {
    SceneWait wait;
    wait.cancelled = [&] { return cancel.load(); };
    cancelled = cache->Insert("big", big, wait);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  cancel = true;
  cancelled_call.join();
  patient_call.join();
  EXPECT_EQ(cancelled.status().code(), absl::StatusCode::kCancelled);
  ASSERT_TRUE(patient.ok()) << patient.status();
  EXPECT_EQ(cache->Lookup("big").get(), patient->get());
  EXPECT_EQ(counts.builds, 1);
  EXPECT_EQ(counts.event(SceneCacheEvent::kWaitCancelled), 1);
  EXPECT_EQ(counts.event(SceneCacheEvent::kBuildAbandoned), 0);
}

TEST(SceneCacheTest, ALookupOfACachedSceneDoesNotWaitForABuild) {
  Counts counts;
  auto cache = MakeCache(Arm(), 4, &counts);
  ASSERT_TRUE(cache->Insert("small", BoxAt(5.0)).ok());
  const scene::Scene big = RandomMesh(150000);
  std::thread build([&] { EXPECT_TRUE(cache->Insert("big", big).ok()); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const Clock::time_point start = Clock::now();
  auto small = cache->Insert("small", BoxAt(5.0), WaitFor(std::chrono::milliseconds(100)));
  const double took = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_TRUE(small.ok()) << small.status();
  EXPECT_LT(took, 0.05);
  EXPECT_EQ(cache->Lookup("big"), nullptr);  // still building
  build.join();
  EXPECT_NE(cache->Lookup("big"), nullptr);
}

}  // namespace
}  // namespace vrc::rpc
