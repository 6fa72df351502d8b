#include "internal/collision_service/collision_metrics.h"

#include "internal/collision_service/scene_cache.h"
#include "internal/metrics/metrics.h"

namespace vrc::rpc {

const char* CollisionMethodName(CollisionMethod method) {
  static constexpr std::array<const char*, kNumCollisionMethods> kNames = {
      "GetModelInfo", "RegisterScene", "CheckLinkPose", "CheckLinkPoses", "CheckAngles",
      "CheckBatch",   "CheckMotion",   "FindContact",   "CheckStream",    "RegisterModel"};
  return kNames[static_cast<int>(method)];
}

CollisionMetrics::CollisionMetrics(prometheus::Registry& registry) {
  auto& queries = prometheus::BuildCounter()
                      .Name("vrc_collisiond_queries_total")
                      .Help("Calls (CheckStream: messages) answered, by method, any status")
                      .Register(registry);
  auto& configurations = prometheus::BuildCounter()
                             .Name("vrc_collisiond_configurations_total")
                             .Help("Configurations checked (CD queries), by method")
                             .Register(registry);
  auto& latency = prometheus::BuildHistogram()
                      .Name("vrc_collisiond_query_latency_seconds")
                      .Help("Handler time per call (CheckStream: per message), by method")
                      .Register(registry);
  for (int m = 0; m < kNumCollisionMethods; ++m) {
    const char* name = CollisionMethodName(static_cast<CollisionMethod>(m));
    method[m].queries = &queries.Add({{"method", name}});
    method[m].configurations = &configurations.Add({{"method", name}});
    method[m].latency = &latency.Add({{"method", name}}, metrics::LatencyBucketsSeconds());
  }
  errors = &prometheus::BuildCounter()
                .Name("vrc_collisiond_errors_total")
                .Help("Calls (CheckStream: messages) answered with an error, by method and code")
                .Register(registry);
  batch_size = &prometheus::BuildHistogram()
                    .Name("vrc_collisiond_batch_size_configurations")
                    .Help("Configurations per CheckBatch (unary and in CheckStream)")
                    .Register(registry)
                    .Add({}, metrics::BatchSizeBuckets());
  cache_hits = &prometheus::BuildCounter()
                    .Name("vrc_collisiond_scene_cache_hits_total")
                    .Help("Checks whose scene hash was cached")
                    .Register(registry)
                    .Add({});
  cache_misses = &prometheus::BuildCounter()
                      .Name("vrc_collisiond_scene_cache_misses_total")
                      .Help("Checks whose scene hash was not cached (NOT_FOUND or inline scene)")
                      .Register(registry)
                      .Add({});
  scene_builds = &prometheus::BuildCounter()
                      .Name("vrc_collisiond_scene_builds_total")
                      .Help("Scenes whose collision checker was built (registered or inline)")
                      .Register(registry)
                      .Add({});
  scenes_cached = &prometheus::BuildGauge()
                       .Name("vrc_collisiond_scenes_cached")
                       .Help("Scenes in the cache")
                       .Register(registry)
                       .Add({});
  scene_cache_bytes = &prometheus::BuildGauge()
                           .Name("vrc_collisiond_scene_cache_bytes")
                           .Help(
                               "Estimated memory of the cached scenes' collision geometry "
                               "(bytes, from their triangle, vertex and object counts)")
                           .Register(registry)
                           .Add({});
  auto& refused = prometheus::BuildCounter()
                      .Name("vrc_collisiond_scenes_refused_total")
                      .Help("Scenes refused (RESOURCE_EXHAUSTED) for a bound, by bound")
                      .Register(registry);
  auto& waits = prometheus::BuildCounter()
                    .Name("vrc_collisiond_scene_build_waits_ended_total")
                    .Help("Calls that stopped waiting for a scene build, by reason")
                    .Register(registry);
  auto& evictions = prometheus::BuildCounter()
                        .Name("vrc_collisiond_scene_cache_evictions_total")
                        .Help("Scenes dropped from the cache, by the bound that dropped them")
                        .Register(registry);
  using E = SceneCacheEvent;
  scene_events[static_cast<int>(E::kRefusedTriangles)] =
      &refused.Add({{"bound", "max_scene_triangles"}});
  scene_events[static_cast<int>(E::kRefusedBytes)] = &refused.Add({{"bound", "max_scene_bytes"}});
  scene_events[static_cast<int>(E::kWaitDeadline)] = &waits.Add({{"reason", "deadline"}});
  scene_events[static_cast<int>(E::kWaitCancelled)] = &waits.Add({{"reason", "cancelled"}});
  scene_events[static_cast<int>(E::kBuildAbandoned)] =
      &prometheus::BuildCounter()
           .Name("vrc_collisiond_scene_builds_abandoned_total")
           .Help("Scene builds dropped or not cached because no call waited for them any more")
           .Register(registry)
           .Add({});
  scene_events[static_cast<int>(E::kEvictedCount)] = &evictions.Add({{"bound", "count"}});
  scene_events[static_cast<int>(E::kEvictedBytes)] = &evictions.Add({{"bound", "bytes"}});
  model_hits =
      &prometheus::BuildCounter()
           .Name("vrc_collisiond_model_cache_hits_total")
           .Help("Checks (and GetModelInfo, RegisterModel calls) whose model hash was held")
           .Register(registry)
           .Add({});
  model_misses = &prometheus::BuildCounter()
                      .Name("vrc_collisiond_model_cache_misses_total")
                      .Help("Checks whose model hash was not held (NOT_FOUND or inline model)")
                      .Register(registry)
                      .Add({});
  model_builds = &prometheus::BuildCounter()
                      .Name("vrc_collisiond_model_builds_total")
                      .Help("Robot models built from packages (registered or inline)")
                      .Register(registry)
                      .Add({});
  models_cached = &prometheus::BuildGauge()
                       .Name("vrc_collisiond_models_cached")
                       .Help("Robot models held (the one started with included)")
                       .Register(registry)
                       .Add({});
  model_cache_bytes = &prometheus::BuildGauge()
                           .Name("vrc_collisiond_model_cache_bytes")
                           .Help("Package bytes of the cached models (the start model not counted)")
                           .Register(registry)
                           .Add({});
  auto& models_refused =
      prometheus::BuildCounter()
          .Name("vrc_collisiond_models_refused_total")
          .Help("Model packages refused (RESOURCE_EXHAUSTED) for a bound, by bound")
          .Register(registry);
  auto& model_waits = prometheus::BuildCounter()
                          .Name("vrc_collisiond_model_build_waits_ended_total")
                          .Help("Calls that stopped waiting for a model build, by reason")
                          .Register(registry);
  auto& model_evictions = prometheus::BuildCounter()
                              .Name("vrc_collisiond_model_cache_evictions_total")
                              .Help("Models dropped from the cache, by the bound that dropped them")
                              .Register(registry);
  model_events[static_cast<int>(E::kRefusedTriangles)] =
      &models_refused.Add({{"bound", "max_model_triangles"}});
  model_events[static_cast<int>(E::kRefusedBytes)] =
      &models_refused.Add({{"bound", "max_model_bytes"}});
  model_events[static_cast<int>(E::kWaitDeadline)] = &model_waits.Add({{"reason", "deadline"}});
  model_events[static_cast<int>(E::kWaitCancelled)] = &model_waits.Add({{"reason", "cancelled"}});
  model_events[static_cast<int>(E::kBuildAbandoned)] =
      &prometheus::BuildCounter()
           .Name("vrc_collisiond_model_builds_abandoned_total")
           .Help("Model builds dropped or not cached because no call waited for them any more")
           .Register(registry)
           .Add({});
  model_events[static_cast<int>(E::kEvictedCount)] = &model_evictions.Add({{"bound", "count"}});
  model_events[static_cast<int>(E::kEvictedBytes)] = &model_evictions.Add({{"bound", "bytes"}});
  in_flight = &prometheus::BuildGauge()
                   .Name("vrc_collisiond_in_flight_requests")
                   .Help("Calls and stream messages being handled")
                   .Register(registry)
                   .Add({});
  open_streams = &prometheus::BuildGauge()
                      .Name("vrc_collisiond_open_streams")
                      .Help("CheckStream calls open (served, not refused)")
                      .Register(registry)
                      .Add({});
  streams_refused = &prometheus::BuildCounter()
                         .Name("vrc_collisiond_streams_refused_total")
                         .Help("CheckStream calls ended at once: --max-streams were open")
                         .Register(registry)
                         .Add({});
  checks_shed = &prometheus::BuildCounter()
                     .Name("vrc_collisiond_checks_shed_total")
                     .Help(
                         "Checks refused at once (RESOURCE_EXHAUSTED): --max-waiting-checks "
                         "calls were already waiting for a worker")
                     .Register(registry)
                     .Add({});
}

void CollisionMetrics::Record(CollisionMethod m, const absl::Status& status,
                              uint64_t configurations, double seconds) {
  PerMethod& mm = method[static_cast<int>(m)];
  mm.queries->Increment();
  mm.configurations->Increment(static_cast<double>(configurations));
  if (!status.ok()) {
    errors
        ->Add(
            {{"method", CollisionMethodName(m)}, {"code", absl::StatusCodeToString(status.code())}})
        .Increment();
  }
  mm.latency->Observe(seconds);
}

}  // namespace vrc::rpc
