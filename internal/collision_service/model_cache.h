// ModelCache: a collision pod's robot models, by collision-model hash (collision::
// CollisionModelHash of the robot, the padding and the allowed-collision matrix), each built from
// a model::RobotPackage sent by a client. gRPC-free: the collision service (collision_service.h)
// resolves a call's model here and maps what it gets to the wire. The LRU, its bounds and the
// single-flight builds on a build thread are ContentCache's (content_cache.h).
//
// A model is built as the planner builds its own: RobotModel::LoadPackage, then
// ComputeAllowedCollisionMatrix with its defaults (an SRDF's pairs alone when the package has
// one), then the hash. Insert names the hash the client expects; a package that builds another
// model is refused, so a cached model is always the one its hash names.
//
// Bounds. A package of more than max_model_bytes bytes (RobotPackage::ByteSize) is refused before
// anything is built; a built model with more than max_model_triangles collision triangles is
// refused before it is cached (both RESOURCE_EXHAUSTED naming the bound and the value). The cache
// holds at most `capacity` models and at most max_bytes of their packages' bytes (what the cache
// counts: the built model holds less, 12 bytes per triangle and 24 per vertex against binary
// STL's 50 per triangle; the BVHs each scene's checker builds of the robot are counted by
// neither cache, as collision::EstimateFclFootprint leaves the robot out), least recently used
// out. A model Pin()ned (the one a pod starts with) is never dropped
// and not counted in the bytes.
//
// Thread-safety: every method may be called from many threads at once. A CachedModel is
// immutable.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision_service/content_cache.h"
#include "internal/collision_service/scene_cache.h"
#include "internal/model/robot_model.h"
#include "internal/model/robot_package.h"

namespace vrc::rpc {

struct CachedModel {
  std::string hash;  // CollisionModelHash(robot, padding_m, acm)
  std::shared_ptr<const model::RobotModel> robot;
  double padding_m = 0;
  collision::AllowedCollisionMatrix acm;
  uint64_t triangles = 0;      // collision triangles of the robot's meshes
  uint64_t package_bytes = 0;  // RobotPackage::ByteSize() of what it was built from; 0: preloaded
  // What a scene's checker is built for (SceneCache's key and robot).
  SceneModel scene_model() const;
};

// The model of `robot` with `padding_m` and the default allowed-collision matrix.
// INVALID_ARGUMENT for a padding that is negative or not finite.
absl::StatusOr<std::shared_ptr<const CachedModel>> MakeCachedModel(
    std::shared_ptr<const model::RobotModel> robot, double padding_m, uint64_t package_bytes = 0);

struct ModelCacheOptions {
  int capacity = 64;                         // models kept, >= 1
  uint64_t max_bytes = uint64_t{256} << 20;  // packages' bytes cached, >= max_model_bytes
  // One package, >= 1; well under the 64 MiB message limit, which a check carrying it inline
  // (with its scene) must fit.
  uint64_t max_model_bytes = uint64_t{32} << 20;
  uint64_t max_model_triangles = 2000000;  // one built model, >= 1
  // Called once per model built (outside the cache's lock), with the number of models (pinned
  // ones included) and the bytes held after every change, and once per event (kRefused*: the
  // per-model bounds); each may be empty. For metrics.
  std::function<void()> on_build;
  std::function<void(int models)> on_size;
  std::function<void(uint64_t bytes)> on_bytes;
  std::function<void(CacheEvent)> on_event;
};

class ModelCache {
 public:
  // INVALID_ARGUMENT for options out of range (named). Starts the build thread.
  static absl::StatusOr<std::unique_ptr<ModelCache>> Create(ModelCacheOptions options);
  ~ModelCache();

  // Keeps `model` for the cache's lifetime (never dropped, not counted in bytes()).
  void Pin(std::shared_ptr<const CachedModel> model);
  // The first model pinned, or null.
  std::shared_ptr<const CachedModel> pinned() const;

  // The model with this hash (pinned or cached, made the most recently used); null when absent.
  std::shared_ptr<const CachedModel> Lookup(const std::string& hash);
  // The model with hash `expected_hash`: cached, else built from `package` with `padding_m` (on
  // the build thread, shared with concurrent Inserts of the same hash, waiting as `wait` says).
  // `expected_hash` empty: the package is built on the caller's thread (its hash is not known
  // before) and then cached under the hash it builds. Errors, nothing cached: RESOURCE_EXHAUSTED
  // for a package over max_model_bytes (checked first) or a model over max_model_triangles;
  // INVALID_ARGUMENT for a bad padding, a package that does not build (LoadPackage's message,
  // whatever its code) or one that builds a model whose hash is not `expected_hash` (naming
  // both); ContentCache::Insert's DEADLINE_EXCEEDED / CANCELLED / UNAVAILABLE. *was_cached (may
  // be null) says whether the model was held already (false when a build made it, this call's or
  // one it shared).
  absl::StatusOr<std::shared_ptr<const CachedModel>> Insert(const std::string& expected_hash,
                                                            const model::RobotPackage& package,
                                                            double padding_m,
                                                            const CacheWait& wait = {},
                                                            bool* was_cached = nullptr);
  int size() const;        // models held, pinned ones included
  uint64_t bytes() const;  // packages' bytes of the cached (not pinned) models

 private:
  struct State;
  explicit ModelCache(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace vrc::rpc
