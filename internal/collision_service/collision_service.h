// CollisionServiceImpl: vrc.v1.CollisionService over the core's FCL checker (collisiond).
//
// Stateless as the proto says: the pod holds a bounded cache of robot models by collision-model
// hash (model_cache.h: built from the packages clients send, plus, pinned, the one it was started
// with, if any) and a bounded cache of scenes per model (scene_cache.h: keyed by the model's and
// the scene's hashes), whose checkers each call leases for its duration.
//
// Every check: the context's model hash must be held (NOT_FOUND "model HASH not registered")
// unless the context carries the model inline (context.model, context.model_padding_m), which is
// then built (on the model cache's build thread, shared by concurrent calls) and must hash to
// model_hash (INVALID_ARGUMENT naming both; a package that does not build is INVALID_ARGUMENT
// naming the file and element; over a model bound RESOURCE_EXHAUSTED naming it; nothing is cached
// then); the scene hash must be cached for that model (NOT_FOUND "scene HASH not registered")
// unless the context carries the scene inline, which must hash to scene_hash (INVALID_ARGUMENT)
// and is then cached; a scene (registered or inline) over a bound of scene_cache.h is
// RESOURCE_EXHAUSTED naming the bound and the scene's value; the input is validated through
// convert.h (INVALID_ARGUMENT naming the field); the deadline is honoured (a call that arrives
// late returns DEADLINE_EXCEEDED at once; a long batch or motion checks for cancellation every
// kCancelCheckEvery configurations and stops). configurations_checked is what the checker
// examined for the call (its stats().configurations difference): a link pose (CheckLinkPose) is
// not a configuration and counts 0.
//
// A CheckStream keeps the checker it leased while its messages name the same scene (the plan's
// self-pair history stays with its stream). CheckStream is on gRPC's async API: the service is an
// AsyncMethod for rpc::Server, whose completion-queue threads read, check and answer each message
// on one thread (async_method.h says why). A client's cancellation is seen between messages (and
// the stream's deadline within one), since the thread checking a message is the one that would
// deliver the cancellation. A message that takes long (a scene sent inline the first time, a batch
// of thousands) holds its queue's thread, and the streams on that queue wait for it; the unary
// methods stay on the sync pool for that reason (a scene build on one queue's thread would hold
// back the calls bound to that queue).
//
// At most `max_concurrent_checks` checks compute at once; further calls (and stream messages)
// wait for a slot until their deadline, at most `max_waiting_checks` of them: one more is refused
// at once with RESOURCE_EXHAUSTED "collisiond overloaded: ..." (overload.h), counted in
// checks_shed_total, so that a pod under more load than it can serve answers every call
// promptly (served or refused) instead of queueing it until its deadline. Open streams hold no slot
// while they wait for a message. A new scene or model (RegisterScene / RegisterModel, or inline) is
// built on its cache's build thread, not in a slot: its call gives its slot up while it waits,
// until its deadline or cancellation (DEADLINE_EXCEEDED / CANCELLED; a build nobody waits for is
// abandoned, content_cache.h), so checks on cached models and scenes go on during a long build. A
// stream message waiting for a build still holds its completion queue's thread (see above), until
// the stream's deadline.
//
// Metrics (registry given at construction), names vrc_collisiond_*:
//   queries_total{method}                 calls (stream: messages) answered, any status
//   configurations_total{method}          configurations checked
//   errors_total{method,code}             calls answered with an error status
//   query_latency_seconds{method}         handler time (histogram, metrics::LatencyBucketsSeconds)
//   batch_size_configurations             configurations per CheckBatch (unary and stream)
//   scene_cache_hits_total, scene_cache_misses_total, scenes_cached
//   scene_cache_bytes                     estimated bytes of the cached scenes (scene_cache.h)
//   scenes_refused_total{bound}           scenes over max_scene_triangles / max_scene_bytes
//   scene_build_waits_ended_total{reason} calls that stopped waiting for a build: deadline,
//                                         cancelled
//   scene_builds_abandoned_total          builds dropped or not cached: nobody waited any more
//   scene_cache_evictions_total{bound}    scenes dropped for the cache's count or bytes bound
//   scene_builds_total                    checkers built for new scenes (concurrent calls for the
//                                         same new scene share one build)
//   model_cache_hits_total, model_cache_misses_total, models_cached (the pinned one included)
//   model_cache_bytes                     package bytes of the cached models (model_cache.h)
//   model_builds_total                    models built from packages (shared like scenes')
//   models_refused_total{bound}           packages over max_model_bytes / max_model_triangles
//   model_cache_evictions_total{bound}, model_build_waits_ended_total{reason},
//   model_builds_abandoned_total          as the scene ones, for models
//   in_flight_requests                    calls and stream messages being handled
//   open_streams                          CheckStream calls open
//   checks_shed_total                     checks refused at once: max_waiting_checks were waiting
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "internal/collision_service/model_cache.h"
#include "internal/collision_service/scene_cache.h"
#include "internal/model/robot_model.h"
#include "internal/rpc/async_method.h"
#include "prometheus/registry.h"
#include "vrc/v1/collision.grpc.pb.h"

namespace vrc::rpc {

struct CollisionServiceOptions {
  double padding_m = 0.0;  // the start model's links grow by this much (m, >= 0)
  // Model bounds (ModelCacheOptions, whose defaults these are; model_cache.h says what they
  // count).
  uint64_t model_cache_bytes = ModelCacheOptions().max_bytes;      // packages' bytes cached
  uint64_t max_model_bytes = ModelCacheOptions().max_model_bytes;  // one package, <= the cache's
  uint64_t max_model_triangles = ModelCacheOptions().max_model_triangles;  // one model, >= 1
  int scene_cache_size = 64;  // scenes kept (least recently used evicted), >= 1
  // Scene bounds (SceneCacheOptions, whose defaults these are; scene_cache.h says why those).
  uint64_t scene_cache_bytes = SceneCacheOptions().max_bytes;      // estimated bytes cached
  uint64_t max_scene_bytes = SceneCacheOptions().max_scene_bytes;  // one scene, <= the cache's
  uint64_t max_scene_triangles = SceneCacheOptions().max_scene_triangles;  // one scene, >= 1
  int max_batch_configurations = 65536;  // per CheckBatch, and per motion (its samples), >= 1
  int max_concurrent_checks = 1;         // checks computing at once (collisiond: --threads), >= 1
  // Calls (and stream messages) waiting for a compute slot at once; one more is refused (see
  // above). A planner holds one call per pod per plan in progress, so the default serves 64
  // concurrent plans per pod before it sheds. >= 0 (0: refuse whatever cannot compute at once).
  int max_waiting_checks = 64;
  // CheckStreams open at once; one more is ended at once with RESOURCE_EXHAUSTED. An open stream
  // whose client writes and never reads still holds its transport buffers and a message, so this
  // bounds what streams can take of the pod's memory (the README's "Under abuse" table has the
  // cost per stream). A planner holds one stream per plan in progress per pod.
  int max_open_streams = 512;  // >= 1
};

class CollisionServiceImpl final
    : public v1::CollisionService::WithAsyncMethod_CheckStream<v1::CollisionService::Service>,
      public AsyncMethod {
 public:
  // Configurations between two cancellation/deadline checks in a batch or motion: a cancelled
  // call stops within that many checks.
  static constexpr int kCancelCheckEvery = 32;

  // With `robot` (may be null: a pod that holds no model until one is registered): computes its
  // allowed-collision matrix and model hash, pins it in the model cache, builds its empty scene's
  // checker (and caches it). Errors: INVALID_ARGUMENT for bad options (named), the checker's
  // errors. `registry` may be null (no metrics); it must outlive the service.
  static absl::StatusOr<std::unique_ptr<CollisionServiceImpl>> Create(
      std::shared_ptr<const model::RobotModel> robot, const CollisionServiceOptions& options,
      prometheus::Registry* registry);
  ~CollisionServiceImpl() override;

  // The start model's collision-model hash (ModelInfo.model_hash): CollisionModelHash(robot,
  // padding, ACM); empty without one.
  const std::string& model_hash() const;

  grpc::Status GetModelInfo(grpc::ServerContext* context, const v1::GetModelInfoRequest* request,
                            v1::ModelInfo* response) override;
  grpc::Status RegisterScene(grpc::ServerContext* context, const v1::RegisterSceneRequest* request,
                             v1::RegisterSceneResponse* response) override;
  grpc::Status RegisterModel(grpc::ServerContext* context, const v1::RegisterModelRequest* request,
                             v1::RegisterModelResponse* response) override;
  grpc::Status CheckLinkPose(grpc::ServerContext* context, const v1::CheckLinkPoseRequest* request,
                             v1::CheckResponse* response) override;
  grpc::Status CheckLinkPoses(grpc::ServerContext* context,
                              const v1::CheckLinkPosesRequest* request,
                              v1::CheckResponse* response) override;
  grpc::Status CheckAngles(grpc::ServerContext* context, const v1::CheckAnglesRequest* request,
                           v1::CheckResponse* response) override;
  grpc::Status CheckBatch(grpc::ServerContext* context, const v1::CheckBatchRequest* request,
                          v1::CheckBatchResponse* response) override;
  grpc::Status CheckMotion(grpc::ServerContext* context, const v1::CheckMotionRequest* request,
                           v1::CheckResponse* response) override;
  grpc::Status FindContact(grpc::ServerContext* context, const v1::CheckAnglesRequest* request,
                           v1::FindContactResponse* response) override;
  // AsyncMethod: posts the request for the next CheckStream call on `cq`.
  void Listen(grpc::ServerCompletionQueue* cq) override;

 private:
  struct Impl;
  class StreamCall;
  explicit CollisionServiceImpl(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vrc::rpc
