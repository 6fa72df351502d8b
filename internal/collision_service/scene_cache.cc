#include "internal/collision_service/scene_cache.h"

#include <future>
#include <list>
#include <unordered_map>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/common/mutex.h"

namespace vrc::rpc {

using collision::FclCollisionChecker;

class SceneCache::Entry {
 public:
  Entry(std::string hash, std::unique_ptr<const FclCollisionChecker> prototype, size_t max_pooled)
      : hash_(std::move(hash)), prototype_(std::move(prototype)), max_pooled_(max_pooled) {}
  const std::string& hash() const { return hash_; }

  std::unique_ptr<FclCollisionChecker> Take() {
    {
      MutexLock lock(&mu_);
      if (!pool_.empty()) {
        std::unique_ptr<FclCollisionChecker> checker = std::move(pool_.back());
        pool_.pop_back();
        return checker;
      }
    }
    return prototype_->Clone();
  }
  void Give(std::unique_ptr<FclCollisionChecker> checker) {
    MutexLock lock(&mu_);
    if (pool_.size() < max_pooled_) pool_.push_back(std::move(checker));
  }

 private:
  const std::string hash_;
  const std::unique_ptr<const FclCollisionChecker> prototype_;  // never checks; only Clone()d
  const size_t max_pooled_;
  Mutex mu_;
  std::vector<std::unique_ptr<FclCollisionChecker>> pool_ ABSL_GUARDED_BY(mu_);
};

SceneCache::Lease::Lease(std::shared_ptr<Entry> entry)
    : entry_(std::move(entry)), checker_(entry_->Take()) {}
SceneCache::Lease::~Lease() { entry_->Give(std::move(checker_)); }

struct SceneCache::State {
  std::shared_ptr<const model::RobotModel> robot;
  collision::FclOptions fcl;
  SceneCacheOptions options;

  mutable Mutex mu;
  std::list<std::shared_ptr<Entry>> lru ABSL_GUARDED_BY(mu);  // most recently used first
  std::unordered_map<std::string, std::list<std::shared_ptr<Entry>>::iterator> index
      ABSL_GUARDED_BY(mu);
  // Scenes being built, by hash: later Inserts of the same scene wait for the first build.
  std::unordered_map<std::string, std::shared_future<absl::StatusOr<std::shared_ptr<Entry>>>>
      building ABSL_GUARDED_BY(mu);

  absl::StatusOr<std::shared_ptr<Entry>> Build(const std::string& hash,
                                               const scene::Scene& scene) const {
    if (options.on_build) options.on_build();
    absl::StatusOr<std::unique_ptr<FclCollisionChecker>> checker =
        FclCollisionChecker::Create(*robot, scene, fcl);
    if (!checker.ok()) return checker.status();
    return std::make_shared<Entry>(hash, *std::move(checker), options.max_pooled_checkers);
  }
};

absl::StatusOr<std::unique_ptr<SceneCache>> SceneCache::Create(
    std::shared_ptr<const model::RobotModel> robot, collision::FclOptions fcl,
    SceneCacheOptions options) {
  if (options.capacity < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("scene cache capacity must be >= 1, got ", options.capacity));
  }
  auto state = std::make_unique<State>();
  state->robot = std::move(robot);
  state->fcl = std::move(fcl);
  state->options = std::move(options);
  return std::unique_ptr<SceneCache>(new SceneCache(std::move(state)));
}

SceneCache::SceneCache(std::unique_ptr<State> state) : state_(std::move(state)) {}
SceneCache::~SceneCache() = default;

std::shared_ptr<SceneCache::Entry> SceneCache::Lookup(const std::string& hash) {
  MutexLock lock(&state_->mu);
  auto it = state_->index.find(hash);
  if (it == state_->index.end()) return nullptr;
  state_->lru.splice(state_->lru.begin(), state_->lru, it->second);
  return *it->second;
}

absl::StatusOr<std::shared_ptr<SceneCache::Entry>> SceneCache::Insert(const std::string& hash,
                                                                      const scene::Scene& scene) {
  State& s = *state_;
  std::promise<absl::StatusOr<std::shared_ptr<Entry>>> promise;
  std::shared_future<absl::StatusOr<std::shared_ptr<Entry>>> pending;
  {
    MutexLock lock(&s.mu);
    if (auto it = s.index.find(hash); it != s.index.end()) {
      s.lru.splice(s.lru.begin(), s.lru, it->second);
      return *it->second;
    }
    if (auto it = s.building.find(hash); it != s.building.end()) {
      pending = it->second;
    } else {
      s.building.emplace(hash, promise.get_future().share());
    }
  }
  if (pending.valid()) return pending.get();  // another call builds this scene
  absl::StatusOr<std::shared_ptr<Entry>> result = s.Build(hash, scene);
  int scenes = -1;
  {
    MutexLock lock(&s.mu);
    s.building.erase(hash);
    if (result.ok()) {
      s.lru.push_front(*result);
      s.index[hash] = s.lru.begin();
      while (static_cast<int>(s.lru.size()) > s.options.capacity) {
        s.index.erase(s.lru.back()->hash());
        s.lru.pop_back();
      }
      scenes = static_cast<int>(s.lru.size());
    }
  }
  if (scenes >= 0 && s.options.on_size) s.options.on_size(scenes);
  promise.set_value(result);
  return result;
}

int SceneCache::size() const {
  MutexLock lock(&state_->mu);
  return static_cast<int>(state_->lru.size());
}

FclCollisionChecker& SceneCache::LeaseFor(std::shared_ptr<Entry> entry,
                                          std::unique_ptr<Lease>* kept,
                                          std::unique_ptr<Lease>* own) {
  std::unique_ptr<Lease>& lease = kept != nullptr ? *kept : *own;
  if (lease == nullptr || lease->entry() != entry.get()) {
    lease.reset();  // back to its pool first: the new lease may take it again
    lease = std::make_unique<Lease>(std::move(entry));
  }
  return lease->checker();
}

}  // namespace vrc::rpc
