#include "internal/planner_service/checker_factory.h"

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "internal/common/check.h"
#include "internal/common/mutex.h"

namespace vrc::planner {

CheckerFactory MakeInProcessCheckerFactory(std::shared_ptr<const model::RobotModel> robot,
                                           collision::FclOptions options, int max_scenes,
                                           std::shared_ptr<PlannerMetrics> metrics,
                                           std::string robot_label) {
  VRC_CHECK(robot != nullptr);
  if (robot_label.empty()) robot_label = robot->name();
  VRC_CHECK(max_scenes >= 1);
  struct Entry {
    std::string scene_hash;
    std::shared_ptr<const collision::FclCollisionChecker> prototype;
    uint64_t last_used = 0;
  };
  struct Cache {
    Mutex mu;
    std::vector<Entry> entries ABSL_GUARDED_BY(mu);
    uint64_t clock ABSL_GUARDED_BY(mu) = 0;
  };
  auto cache = std::make_shared<Cache>();
  return [robot = std::move(robot), options = std::move(options), max_scenes, cache,
          metrics = std::move(metrics), robot_label = std::move(robot_label)](
             const scene::Scene& scene, const std::string& scene_hash)
             -> absl::StatusOr<std::unique_ptr<collision::CollisionChecker>> {
    {
      MutexLock lock(&cache->mu);
      for (Entry& e : cache->entries) {
        if (e.scene_hash == scene_hash) {
          e.last_used = ++cache->clock;
          return std::unique_ptr<collision::CollisionChecker>(e.prototype->Clone());
        }
      }
    }
    // Built outside the lock: a new scene does not hold up plans in the cached ones. Two
    // requests for the same new scene may both build it; the first one stored is kept.
    absl::StatusOr<std::unique_ptr<collision::FclCollisionChecker>> built =
        collision::FclCollisionChecker::Create(*robot, scene, options);
    if (!built.ok()) return built.status();
    if (metrics != nullptr) metrics->RecordSceneCheckerBuilt(robot_label);
    std::shared_ptr<const collision::FclCollisionChecker> prototype = *std::move(built);
    MutexLock lock(&cache->mu);
    auto found = std::find_if(cache->entries.begin(), cache->entries.end(),
                              [&](const Entry& e) { return e.scene_hash == scene_hash; });
    if (found != cache->entries.end()) {
      found->last_used = ++cache->clock;
      return std::unique_ptr<collision::CollisionChecker>(found->prototype->Clone());
    }
    if (static_cast<int>(cache->entries.size()) >= max_scenes) {
      cache->entries.erase(std::min_element(
          cache->entries.begin(), cache->entries.end(),
          [](const Entry& a, const Entry& b) { return a.last_used < b.last_used; }));
    }
    cache->entries.push_back(Entry{scene_hash, prototype, ++cache->clock});
    return std::unique_ptr<collision::CollisionChecker>(prototype->Clone());
  };
}

}  // namespace vrc::planner
