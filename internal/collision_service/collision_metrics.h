// collisiond's Prometheus metrics (vrc_collisiond_*): what CollisionServiceImpl counts per method,
// about its model and scene caches and about its streams. The README's metrics table lists them.
//
// Thread-safety: prometheus-cpp's counters, gauges and histograms may be updated from any thread.
#pragma once

#include <array>
#include <cstdint>

#include "absl/status/status.h"
#include "internal/collision_service/content_cache.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"

namespace vrc::rpc {

// The service's methods, the `method` label of the per-method metrics.
enum class CollisionMethod {
  kGetModelInfo,
  kRegisterScene,
  kCheckLinkPose,
  kCheckLinkPoses,
  kCheckAngles,
  kCheckBatch,
  kCheckMotion,
  kFindContact,
  kCheckStream,
  kRegisterModel,
};
inline constexpr int kNumCollisionMethods = 10;
const char* CollisionMethodName(CollisionMethod method);

struct CollisionMetrics {
  // Registers every family in `registry`, which must outlive this.
  explicit CollisionMetrics(prometheus::Registry& registry);

  // One call (a CheckStream message) handled: its query, its configurations, its handler time and,
  // when `status` is not OK, an error by code.
  void Record(CollisionMethod method, const absl::Status& status, uint64_t configurations,
              double seconds);

  struct PerMethod {
    prometheus::Counter* queries = nullptr;
    prometheus::Counter* configurations = nullptr;
    prometheus::Histogram* latency = nullptr;
  };
  std::array<PerMethod, kNumCollisionMethods> method;
  prometheus::Family<prometheus::Counter>* errors = nullptr;
  prometheus::Histogram* batch_size = nullptr;
  prometheus::Counter* cache_hits = nullptr;
  prometheus::Counter* cache_misses = nullptr;
  prometheus::Counter* scene_builds = nullptr;
  prometheus::Gauge* scenes_cached = nullptr;
  prometheus::Gauge* scene_cache_bytes = nullptr;
  // By SceneCacheEvent (scene_cache.h).
  std::array<prometheus::Counter*, kNumCacheEvents> scene_events{};
  prometheus::Counter* model_hits = nullptr;
  prometheus::Counter* model_misses = nullptr;
  prometheus::Counter* model_builds = nullptr;
  prometheus::Gauge* models_cached = nullptr;
  prometheus::Gauge* model_cache_bytes = nullptr;
  // By CacheEvent (content_cache.h), for the model cache.
  std::array<prometheus::Counter*, kNumCacheEvents> model_events{};
  prometheus::Gauge* in_flight = nullptr;
  prometheus::Gauge* open_streams = nullptr;
  prometheus::Counter* streams_refused = nullptr;
  prometheus::Counter* checks_shed = nullptr;
};

}  // namespace vrc::rpc
