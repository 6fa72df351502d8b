// SceneCache: a collision pod's scenes, by content hash (scene::SceneHash), each with the checker
// its checks lease. gRPC-free: the collision service (collision_service.h) resolves a call's scene
// here and maps what it gets to the wire.
//
// Each cached scene is one immutable FclCollisionChecker prototype and a pool of its Clone()s; a
// Lease takes a clone for the duration of a call (a checker is not thread-safe, a clone is cheap
// and shares the BVHs) and gives it back to the pool (at most max_pooled_checkers kept; the most
// recently returned is leased next, so a plan's checker history stays warm). The cache holds at
// most `capacity` scenes, least recently used dropped first; a dropped scene lives on for the
// leases that still hold it. Building a scene's checker takes a while (the robot's BVHs are built
// per checker), so concurrent Inserts of the same new scene share one build.
//
// Thread-safety: every method may be called from many threads at once; a Lease belongs to one.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "internal/collision/fcl_checker.h"
#include "internal/model/robot_model.h"
#include "internal/scene/scene.h"

namespace vrc::rpc {

struct SceneCacheOptions {
  int capacity = 64;                // scenes kept, >= 1
  size_t max_pooled_checkers = 64;  // clones kept per scene for reuse (more leases clone afresh)
  // Called once per checker built (outside the cache's lock), and with the number of scenes held
  // after every change; either may be empty. For metrics.
  std::function<void()> on_build;
  std::function<void(int scenes)> on_size;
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

  // Scenes are built for `robot` with `fcl` (padding and allowed-collision matrix).
  // INVALID_ARGUMENT for a capacity < 1.
  static absl::StatusOr<std::unique_ptr<SceneCache>> Create(
      std::shared_ptr<const model::RobotModel> robot, collision::FclOptions fcl,
      SceneCacheOptions options);
  ~SceneCache();

  // The scene with this hash, made the most recently used; null when it is not cached.
  std::shared_ptr<Entry> Lookup(const std::string& hash);
  // The cached scene with this hash, else `scene` built and cached under it (the caller has
  // checked that scene hashes to `hash`). A build already running for the hash is waited for and
  // shared. Errors: FclCollisionChecker::Create's (nothing is cached then).
  absl::StatusOr<std::shared_ptr<Entry>> Insert(const std::string& hash, const scene::Scene& scene);
  int size() const;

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
