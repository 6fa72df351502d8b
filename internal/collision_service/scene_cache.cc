#include "internal/collision_service/scene_cache.h"

#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/common/mutex.h"
#include "internal/common/status_macros.h"

namespace vrc::rpc {

using collision::FclCollisionChecker;

class SceneCache::Entry {
 public:
  Entry(std::string hash, std::unique_ptr<const FclCollisionChecker> prototype, size_t max_pooled,
        uint64_t bytes)
      : hash_(std::move(hash)),
        prototype_(std::move(prototype)),
        max_pooled_(max_pooled),
        bytes_(bytes) {}
  const std::string& hash() const { return hash_; }
  uint64_t bytes() const { return bytes_; }  // the scene's estimated footprint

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
  const uint64_t bytes_;
  Mutex mu_;
  std::vector<std::unique_ptr<FclCollisionChecker>> pool_ ABSL_GUARDED_BY(mu_);
};

SceneCache::Lease::Lease(std::shared_ptr<Entry> entry)
    : entry_(std::move(entry)), checker_(entry_->Take()) {}
SceneCache::Lease::~Lease() { entry_->Give(std::move(checker_)); }

struct SceneCache::State {
  SceneModel fallback;  // the model of calls that name none (robot may be null)
  SceneCacheOptions options;
  std::unique_ptr<ContentCache> cache;

  void Event(SceneCacheEvent e) const {
    if (options.on_event) options.on_event(e);
  }

  absl::Status CheckBounds(const collision::FclFootprint& f) const {
    if (f.triangles > options.max_scene_triangles) {
      Event(SceneCacheEvent::kRefusedTriangles);
      return absl::ResourceExhaustedError(
          absl::StrCat("scene has ", f.triangles, " mesh triangles, over the bound ",
                       "max_scene_triangles = ", options.max_scene_triangles));
    }
    if (f.bytes > options.max_scene_bytes) {
      Event(SceneCacheEvent::kRefusedBytes);
      return absl::ResourceExhaustedError(
          absl::StrCat("scene's collision geometry is estimated at ", f.bytes, " bytes (",
                       f.objects, " objects, ", f.triangles, " triangles, ", f.vertices,
                       " vertices), over the bound max_scene_bytes = ", options.max_scene_bytes));
    }
    return absl::OkStatus();
  }

  static std::string Key(const std::string& model_hash, const std::string& scene_hash) {
    return model_hash.empty() ? scene_hash : absl::StrCat(model_hash, "/", scene_hash);
  }

  absl::StatusOr<std::shared_ptr<Entry>> Insert(const SceneModel& model, const std::string& hash,
                                                const scene::Scene& scene, const SceneWait& wait) {
    const collision::FclFootprint footprint = collision::EstimateFclFootprint(scene);
    if (absl::Status bounds = CheckBounds(footprint); !bounds.ok()) return bounds;
    if (model.robot == nullptr) {
      return absl::FailedPreconditionError(
          absl::StrCat("scene ", hash, " names no model and the cache has no robot"));
    }
    const std::string key = Key(model.hash, hash);
    // The build holds its own copies (a scene's meshes are shared, not copied).
    ContentCache::BuildFn build = [this, key, model, scene,
                                   bytes =
                                       footprint.bytes]() -> absl::StatusOr<ContentCache::Value> {
      if (options.on_build) options.on_build();
      absl::StatusOr<std::unique_ptr<FclCollisionChecker>> checker =
          FclCollisionChecker::Create(*model.robot, scene, model.fcl);
      if (!checker.ok()) return checker.status();
      return std::make_shared<Entry>(key, *std::move(checker), options.max_pooled_checkers, bytes);
    };
    VRC_ASSIGN_OR_RETURN(
        ContentCache::Value value,
        cache->Insert(key, footprint.bytes, std::move(build),
                      absl::StrCat("scene ", hash, " (", footprint.triangles, " triangles)"),
                      wait));
    return std::static_pointer_cast<Entry>(std::move(value));
  }
};

absl::StatusOr<std::unique_ptr<SceneCache>> SceneCache::Create(
    std::shared_ptr<const model::RobotModel> robot, collision::FclOptions fcl,
    SceneCacheOptions options) {
  if (options.capacity < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("scene cache capacity must be >= 1, got ", options.capacity));
  }
  VRC_RETURN_IF_ERROR(CheckPerValueBounds("scene", options.max_scene_triangles,
                                          options.max_scene_bytes, options.max_bytes));
  auto state = std::make_unique<State>();
  state->fallback.robot = std::move(robot);
  state->fallback.fcl = std::move(fcl);
  ContentCacheOptions content;
  content.capacity = options.capacity;
  content.max_bytes = options.max_bytes;
  content.on_size = options.on_size;
  content.on_bytes = options.on_bytes;
  content.on_event = options.on_event;
  state->options = std::move(options);
  VRC_ASSIGN_OR_RETURN(state->cache, ContentCache::Create(std::move(content)));
  return std::unique_ptr<SceneCache>(new SceneCache(std::move(state)));
}

SceneCache::SceneCache(std::unique_ptr<State> state) : state_(std::move(state)) {}
SceneCache::~SceneCache() = default;

std::shared_ptr<SceneCache::Entry> SceneCache::Lookup(const std::string& hash) {
  return Lookup("", hash);
}

std::shared_ptr<SceneCache::Entry> SceneCache::Lookup(const std::string& model_hash,
                                                      const std::string& scene_hash) {
  return std::static_pointer_cast<Entry>(state_->cache->Lookup(State::Key(model_hash, scene_hash)));
}

absl::Status SceneCache::CheckBounds(const scene::Scene& scene) const {
  return state_->CheckBounds(collision::EstimateFclFootprint(scene));
}

absl::StatusOr<std::shared_ptr<SceneCache::Entry>> SceneCache::Insert(const std::string& hash,
                                                                      const scene::Scene& scene,
                                                                      const SceneWait& wait) {
  return state_->Insert(state_->fallback, hash, scene, wait);
}

absl::StatusOr<std::shared_ptr<SceneCache::Entry>> SceneCache::Insert(const SceneModel& model,
                                                                      const std::string& hash,
                                                                      const scene::Scene& scene,
                                                                      const SceneWait& wait) {
  return state_->Insert(model, hash, scene, wait);
}

int SceneCache::size() const { return state_->cache->size(); }

uint64_t SceneCache::bytes() const { return state_->cache->bytes(); }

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
