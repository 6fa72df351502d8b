// ContentCache: what a collision pod caches by content hash (its scenes' checkers, scene_cache.h;
// its robot models, model_cache.h), with one build thread. gRPC-free.
//
// Bounds. The cache holds at most `capacity` values and at most max_bytes of their sizes (each
// value's size is given with its Insert, estimated before it is built), counting the value being
// built; least recently used values are dropped first to make room (a dropped value lives on for
// whoever still holds it, and is no longer counted).
//
// Builds. A build runs on the cache's own build thread, one at a time, never on the caller's
// thread: lookups and calls on cached values go on meanwhile. Concurrent Inserts of the same new
// key share one build. A caller waits for its build until its deadline or until its `cancelled`
// says so (polled every kCancelPoll), and then gets DEADLINE_EXCEEDED or CANCELLED; a build nobody
// waits for any more is abandoned: dropped from the queue when it has not started, else not cached
// when it ends (a started build runs to its end). A failed build caches nothing.
//
// Values are type-erased (std::shared_ptr<void>): the typed caches around this one cast them back.
//
// Thread-safety: every method may be called from many threads at once.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace vrc::rpc {

// What happened to an Insert or a build that did not end in a cached value, or to a value dropped
// to make room; for metrics. The typed caches report their own refusals with the first two.
enum class CacheEvent {
  kRefusedTriangles,  // refused: more triangles than the per-value bound
  kRefusedBytes,      // refused: more bytes than the per-value bound
  kWaitDeadline,      // a caller stopped waiting for a build at its deadline
  kWaitCancelled,     // a caller stopped waiting for a build when cancelled
  kBuildAbandoned,    // a build that no caller waited for any more: dropped or not cached
  kEvictedCount,      // a value dropped for `capacity`
  kEvictedBytes,      // a value dropped for max_bytes
};
inline constexpr int kNumCacheEvents = 7;

struct ContentCacheOptions {
  int capacity = 64;                         // values kept, >= 1
  uint64_t max_bytes = uint64_t{256} << 20;  // sizes of the cached values plus the one being built
  // Called with the number of values and their bytes after every change, and once per event;
  // each may be empty. For metrics.
  std::function<void(int values)> on_size;
  std::function<void(uint64_t bytes)> on_bytes;
  std::function<void(CacheEvent)> on_event;
};

// How long an Insert waits for its build: until `deadline`, or until `cancelled` (may be empty)
// returns true.
struct CacheWait {
  std::chrono::system_clock::time_point deadline = std::chrono::system_clock::time_point::max();
  std::function<bool()> cancelled;
};

// The per-value bounds of a typed cache: OK when max_triangles >= 1 and 1 <= max_one_bytes <=
// max_bytes, else INVALID_ARGUMENT naming the option ("max_scene_triangles must be >= 1, got 0",
// "max_model_bytes must be in 1..max_bytes (N), got M"); `what` is "scene" or "model".
absl::Status CheckPerValueBounds(const std::string& what, uint64_t max_triangles,
                                 uint64_t max_one_bytes, uint64_t max_bytes);

class ContentCache {
 public:
  using Value = std::shared_ptr<void>;
  // Builds the value, on the build thread. Its error is Insert's (nothing is cached).
  using BuildFn = std::function<absl::StatusOr<Value>()>;

  // How often a waiting Insert asks its `cancelled`.
  static constexpr std::chrono::milliseconds kCancelPoll{20};

  // INVALID_ARGUMENT for a capacity < 1 or max_bytes < 1. Starts the build thread.
  static absl::StatusOr<std::unique_ptr<ContentCache>> Create(ContentCacheOptions options);
  ~ContentCache();  // waits for a build under way; queued builds' callers get UNAVAILABLE

  // The value under `key`, made the most recently used; null when it is not cached.
  Value Lookup(const std::string& key);
  // The cached value under `key`, else build()'s, cached under it with size `bytes` (<= max_bytes;
  // the caller checked its own per-value bounds). A build already queued or running for the key
  // is waited for and shared. `what` names the value in messages ("scene HASH (12 triangles)").
  // Errors (nothing is cached then): DEADLINE_EXCEEDED / CANCELLED when `wait` ends first
  // ("deadline exceeded while WHAT was being built"), UNAVAILABLE at shutdown, build()'s.
  absl::StatusOr<Value> Insert(const std::string& key, uint64_t bytes, BuildFn build,
                               const std::string& what, const CacheWait& wait = {});
  int size() const;
  uint64_t bytes() const;  // the sizes of the cached values

 private:
  struct Build;
  struct State;
  explicit ContentCache(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace vrc::rpc
