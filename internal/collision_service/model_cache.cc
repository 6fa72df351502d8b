#include "internal/collision_service/model_cache.h"

#include <cmath>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/mutex.h"
#include "internal/common/status_macros.h"

namespace vrc::rpc {

SceneModel CachedModel::scene_model() const {
  SceneModel m;
  m.hash = hash;
  m.robot = robot;
  m.fcl.padding_m = padding_m;
  m.fcl.acm = acm;
  return m;
}

absl::StatusOr<std::shared_ptr<const CachedModel>> MakeCachedModel(
    std::shared_ptr<const model::RobotModel> robot, double padding_m, uint64_t package_bytes) {
  if (!std::isfinite(padding_m) || padding_m < 0) {
    return absl::InvalidArgumentError(absl::StrCat("padding must be >= 0 (m), got ", padding_m));
  }
  auto model = std::make_shared<CachedModel>();
  model->acm = collision::ComputeAllowedCollisionMatrix(*robot);
  model->hash = collision::CollisionModelHash(*robot, padding_m, model->acm);
  model->padding_m = padding_m;
  model->package_bytes = package_bytes;
  for (const model::Link& link : robot->links()) {
    for (const geometry::Geometry& g : link.collision) {
      model->triangles += static_cast<uint64_t>(geometry::TriangleCount(g.shape));
    }
  }
  model->robot = std::move(robot);
  return std::shared_ptr<const CachedModel>(std::move(model));
}

struct ModelCache::State {
  ModelCacheOptions options;
  std::unique_ptr<ContentCache> cache;
  mutable Mutex mu;
  std::vector<std::shared_ptr<const CachedModel>> pinned ABSL_GUARDED_BY(mu);

  void Event(CacheEvent e) const {
    if (options.on_event) options.on_event(e);
  }
  int Pinned() const {
    MutexLock lock(&mu);
    return static_cast<int>(pinned.size());
  }

  absl::Status CheckBounds(const model::RobotPackage& package) const {
    const uint64_t bytes = package.ByteSize();
    if (bytes > options.max_model_bytes) {
      Event(CacheEvent::kRefusedBytes);
      return absl::ResourceExhaustedError(
          absl::StrCat("model package '", package.urdf_name, "' has ", bytes,
                       " bytes, over the bound max_model_bytes = ", options.max_model_bytes));
    }
    return absl::OkStatus();
  }

  // The model the package builds, within the triangle bound and hashing to expected_hash (when
  // given). Runs on the build thread, or on the caller's without an expected hash.
  absl::StatusOr<std::shared_ptr<const CachedModel>> Build(const std::string& expected_hash,
                                                           const model::RobotPackage& package,
                                                           double padding_m) const {
    if (options.on_build) options.on_build();
    absl::StatusOr<model::RobotModel> robot = model::RobotModel::LoadPackage(package);
    if (!robot.ok()) {
      // Whatever LoadPackage's code (a mesh missing from the package is its NOT_FOUND), the
      // package is what is wrong: NOT_FOUND on the wire would mean "send the model".
      return absl::InvalidArgumentError(
          absl::StrCat("model package does not build: ", robot.status().message()));
    }
    VRC_ASSIGN_OR_RETURN(
        std::shared_ptr<const CachedModel> model,
        MakeCachedModel(std::make_shared<const model::RobotModel>(*std::move(robot)), padding_m,
                        package.ByteSize()));
    if (model->triangles > options.max_model_triangles) {
      Event(CacheEvent::kRefusedTriangles);
      return absl::ResourceExhaustedError(
          absl::StrCat("model package '", package.urdf_name, "' builds ", model->triangles,
                       " collision triangles, over the bound max_model_triangles = ",
                       options.max_model_triangles));
    }
    if (!expected_hash.empty() && model->hash != expected_hash) {
      return absl::InvalidArgumentError(absl::StrCat("model package '", package.urdf_name,
                                                     "' builds model ", model->hash,
                                                     ", not model_hash ", expected_hash));
    }
    return model;
  }
};

absl::StatusOr<std::unique_ptr<ModelCache>> ModelCache::Create(ModelCacheOptions options) {
  VRC_RETURN_IF_ERROR(CheckPerValueBounds("model", options.max_model_triangles,
                                          options.max_model_bytes, options.max_bytes));
  auto state = std::make_unique<State>();
  ContentCacheOptions content;
  content.capacity = options.capacity;
  content.max_bytes = options.max_bytes;
  State* s = state.get();
  content.on_size = [s](int models) {
    if (s->options.on_size) s->options.on_size(models + s->Pinned());
  };
  content.on_bytes = options.on_bytes;
  content.on_event = options.on_event;
  state->options = std::move(options);
  VRC_ASSIGN_OR_RETURN(state->cache, ContentCache::Create(std::move(content)));
  return std::unique_ptr<ModelCache>(new ModelCache(std::move(state)));
}

ModelCache::ModelCache(std::unique_ptr<State> state) : state_(std::move(state)) {}
ModelCache::~ModelCache() = default;

void ModelCache::Pin(std::shared_ptr<const CachedModel> model) {
  {
    MutexLock lock(&state_->mu);
    state_->pinned.push_back(std::move(model));
  }
  if (state_->options.on_size) state_->options.on_size(size());
}

std::shared_ptr<const CachedModel> ModelCache::pinned() const {
  MutexLock lock(&state_->mu);
  return state_->pinned.empty() ? nullptr : state_->pinned.front();
}

std::shared_ptr<const CachedModel> ModelCache::Lookup(const std::string& hash) {
  {
    MutexLock lock(&state_->mu);
    for (const std::shared_ptr<const CachedModel>& m : state_->pinned) {
      if (m->hash == hash) return m;
    }
  }
  return std::static_pointer_cast<const CachedModel>(state_->cache->Lookup(hash));
}

absl::StatusOr<std::shared_ptr<const CachedModel>> ModelCache::Insert(
    const std::string& expected_hash, const model::RobotPackage& package, double padding_m,
    const CacheWait& wait, bool* was_cached) {
  bool ignored = false;
  if (was_cached == nullptr) was_cached = &ignored;
  *was_cached = false;
  VRC_RETURN_IF_ERROR(state_->CheckBounds(package));
  if (!std::isfinite(padding_m) || padding_m < 0) {
    return absl::InvalidArgumentError(absl::StrCat("padding must be >= 0 (m), got ", padding_m));
  }
  if (!expected_hash.empty()) {
    if (std::shared_ptr<const CachedModel> held = Lookup(expected_hash)) {
      *was_cached = true;
      return held;
    }
  }
  std::string key = expected_hash;
  ContentCache::BuildFn build;
  if (key.empty()) {
    // Its hash is known only once built: built here, then cached (or found) under it.
    VRC_ASSIGN_OR_RETURN(std::shared_ptr<const CachedModel> model,
                         state_->Build("", package, padding_m));
    if (std::shared_ptr<const CachedModel> held = Lookup(model->hash)) {
      *was_cached = true;
      return held;
    }
    key = model->hash;
    build = [model]() -> absl::StatusOr<ContentCache::Value> {
      return std::const_pointer_cast<CachedModel>(model);
    };
  } else {
    build = [s = state_.get(), key, package, padding_m]() -> absl::StatusOr<ContentCache::Value> {
      VRC_ASSIGN_OR_RETURN(std::shared_ptr<const CachedModel> model,
                           s->Build(key, package, padding_m));
      return std::const_pointer_cast<CachedModel>(model);
    };
  }
  VRC_ASSIGN_OR_RETURN(ContentCache::Value value,
                       state_->cache->Insert(key, package.ByteSize(), std::move(build),
                                             absl::StrCat("model ", key), wait));
  return std::static_pointer_cast<const CachedModel>(std::move(value));
}

int ModelCache::size() const { return state_->cache->size() + state_->Pinned(); }

uint64_t ModelCache::bytes() const { return state_->cache->bytes(); }

}  // namespace vrc::rpc
