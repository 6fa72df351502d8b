// SceneCache: a collision pod's scenes, by the content hash of the model they are checked with and
// their own (scene::SceneHash), each with the checker its checks lease. gRPC-free: the collision
// service (collision_service.h) resolves a call's scene here and maps what it gets to the wire.
// The LRU, its bounds and the single-flight builds on a build thread are ContentCache's
// (content_cache.h); this adds the scene bounds and the checkers' pools.
//
// Each cached scene is one immutable FclCollisionChecker prototype and a pool of its Clone()s; a
// Lease takes a clone for the duration of a call (a checker is not thread-safe, a clone is cheap
// and shares the BVHs) and gives it back to the pool (at most max_pooled_checkers kept; the most
// recently returned is leased next, so a plan's checker history stays warm). A dropped scene lives
// on for the leases that still hold it.
//
// Bounds. One scene may have at most max_scene_triangles mesh triangles and an estimated
// footprint (collision::EstimateFclFootprint) of at most max_scene_bytes; a bigger one is refused
// by Insert with RESOURCE_EXHAUSTED naming the bound and the scene's value, before anything is
// built. The cache holds at most `capacity` scenes and at most max_bytes of estimated footprint,
// counting the scene being built; least recently used scenes are dropped first to make room (a
// dropped scene still leased is not counted: a call's lease is short).
// The defaults are chosen so that a MoveIt workcell with a few meshes of tens of thousands of
// triangles each (a fixture, a part, a conveyor) passes with room to spare, the worst case of
// max_scene_triangles (no shared vertices) stays under max_scene_bytes, and a full cache plus the
// pod's own memory stays under a 512 MiB container limit (the README has the measurements).
//
// Models. A scene's checker is built for one robot model (its geometry, padding and allowed-
// collision matrix: FclCollisionChecker::Create takes the robot with the scene), so a scene is
// cached per (model hash, scene hash) pair: Insert and Lookup with a SceneModel. The robot given
// at Create, if any, is the model of the calls that name none (keyed by the scene hash alone).
//
// Builds. Building a scene's checker takes a while (FCL builds a BVH per mesh, seconds for a
// scene at the bounds), so it runs on the cache's own build thread, one build at a time, never on
// the caller's thread: calls on cached scenes go on meanwhile. Concurrent Inserts of the same new
// scene share one build. A caller waits for its build until its deadline or until its `cancelled`
// says so (polled every kCancelPoll), and then gets DEADLINE_EXCEEDED or CANCELLED; a build nobody
// waits for any more is abandoned: dropped from the queue when it has not started, else not cached
// when it ends (FCL's build of one mesh cannot be interrupted, so a started build runs to its end
// on the build thread, bounded by max_scene_triangles).
//
// Thread-safety: every method may be called from many threads at once; a Lease belongs to one.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "internal/collision/fcl_checker.h"
#include "internal/collision_service/content_cache.h"
#include "internal/model/robot_model.h"
#include "internal/scene/scene.h"

namespace vrc::rpc {

// What happened to an Insert or a build that did not end in a cached scene, or to a scene dropped
// to make room; for metrics (kRefused*: the scene bounds below).
using SceneCacheEvent = CacheEvent;

struct SceneCacheOptions {
  int capacity = 64;                // scenes kept, >= 1
  size_t max_pooled_checkers = 64;  // clones kept per scene for reuse (more leases clone afresh)
  // Footprint bounds (bytes, collision::EstimateFclFootprint), see the header comment:
  // 0 < max_scene_bytes <= max_bytes, max_scene_triangles >= 1.
  uint64_t max_bytes = uint64_t{256} << 20;        // the cached scenes plus the one being built
  uint64_t max_scene_bytes = uint64_t{160} << 20;  // one scene
  uint64_t max_scene_triangles = 250000;           // one scene's mesh triangles
  // Called once per checker built (outside the cache's lock), with the number of scenes and the
  // footprint held after every change, and once per event; each may be empty. For metrics.
  std::function<void()> on_build;
  std::function<void(int scenes)> on_size;
  std::function<void(uint64_t bytes)> on_bytes;
  std::function<void(SceneCacheEvent)> on_event;
};

// How long an Insert waits for its build.
using SceneWait = CacheWait;

// The model a scene's checker is built for: its collision-model hash (the key's first half), the
// robot and the checker settings (padding, allowed-collision matrix) that hash covers.
struct SceneModel {
  std::string hash;
  std::shared_ptr<const model::RobotModel> robot;
  collision::FclOptions fcl;
};

class SceneCache {
 public:
  class Entry;  // one scene: its hash, prototype and pool

  // A clone of one scene's checker for the duration of a call.
  class Lease {
   public:
    explicit Lease(std::shared_ptr<Entry> entry);
    ~Lease();  // the checker goes back to its scene's pool
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    collision::FclCollisionChecker& checker() { return *checker_; }
    const Entry* entry() const { return entry_.get(); }

   private:
    std::shared_ptr<Entry> entry_;
    std::unique_ptr<collision::FclCollisionChecker> checker_;
  };

  // How often a waiting Insert asks its `cancelled`.
  static constexpr std::chrono::milliseconds kCancelPoll = ContentCache::kCancelPoll;

  // Scenes named without a model are built for `robot` (may be null: every call names its model)
  // with `fcl` (padding and allowed-collision matrix). INVALID_ARGUMENT for options out of range
  // (named). Starts the build thread.
  static absl::StatusOr<std::unique_ptr<SceneCache>> Create(
      std::shared_ptr<const model::RobotModel> robot, collision::FclOptions fcl,
      SceneCacheOptions options);
  ~SceneCache();  // waits for a build under way; queued builds' callers get UNAVAILABLE

  // The scene with this hash, made the most recently used; null when it is not cached.
  std::shared_ptr<Entry> Lookup(const std::string& hash);
  // The cached scene with this hash, else `scene` built and cached under it (the caller has
  // checked that scene hashes to `hash`). A build already queued or running for the hash is
  // waited for and shared. Errors (nothing is cached then): RESOURCE_EXHAUSTED for a scene over a
  // bound (checked first, even when the hash is cached), DEADLINE_EXCEEDED / CANCELLED when
  // `wait` ends first, FclCollisionChecker::Create's.
  absl::StatusOr<std::shared_ptr<Entry>> Insert(const std::string& hash, const scene::Scene& scene,
                                                const SceneWait& wait = {});
  // As Lookup and Insert, for the scene checked with `model` (cached under both hashes).
  // FAILED_PRECONDITION when Insert is called without a model on a cache created without a robot.
  std::shared_ptr<Entry> Lookup(const std::string& model_hash, const std::string& scene_hash);
  absl::StatusOr<std::shared_ptr<Entry>> Insert(const SceneModel& model, const std::string& hash,
                                                const scene::Scene& scene,
                                                const SceneWait& wait = {});
  // OK when `scene` is within the per-scene bounds, else the RESOURCE_EXHAUSTED Insert would
  // return (and its event). Lets a caller refuse a scene before hashing it.
  absl::Status CheckBounds(const scene::Scene& scene) const;
  int size() const;
  uint64_t bytes() const;  // estimated footprint of the cached scenes

  // The checker of `entry` for one call: *kept's when it leases this scene (a stream keeps its
  // lease across messages naming the same scene), else a new lease, stored in *kept when kept is
  // not null (the stream's next messages use it) or in *own (returned when the call ends).
  static collision::FclCollisionChecker& LeaseFor(std::shared_ptr<Entry> entry,
                                                  std::unique_ptr<Lease>* kept,
                                                  std::unique_ptr<Lease>* own);

 private:
  struct State;
  explicit SceneCache(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace vrc::rpc
