# The collision service and its clients.
# vrc::scene_cache: a pod's scenes by hash and the checkers its calls lease, over ContentCache
# (the LRU with single-flight builds that models use too) (gRPC-free).
vrc_library(scene_cache SRCS content_cache.cc scene_cache.cc DEPS vrc::collision vrc::scene
  vrc::model absl::status absl::statusor absl::strings)
vrc_test(scene_cache_test SRCS scene_cache_test.cc DEPS vrc::scene_cache vrc::testing)

# vrc::model_cache: a pod's robot models by collision-model hash, built from packages (gRPC-free).
vrc_library(model_cache SRCS model_cache.cc DEPS vrc::scene_cache vrc::collision vrc::model
  absl::status absl::statusor absl::strings)
vrc_test(model_cache_test SRCS model_cache_test.cc DEPS vrc::model_cache vrc::testing)

# vrc::collision_service: CollisionServiceImpl (collisiond's service) over the model and scene caches.
vrc_library(collision_service SRCS collision_service.cc collision_metrics.cc
  DEPS vrc::rpc vrc::scene_cache vrc::model_cache vrc::collision vrc::metrics prometheus-cpp::core
       gRPC::grpc++)

# vrc::stream_balancer: where a process's CheckStreams go among the pods (gRPC-free).
vrc_library(stream_balancer SRCS stream_balancer.cc DEPS vrc::common absl::base)
vrc_test(stream_balancer_test SRCS stream_balancer_test.cc DEPS vrc::stream_balancer)

# vrc::remote_collision: the remote collision checkers (one per paper variant) and the pods they
# ask (CollisionPods), behind collision::CollisionChecker.
vrc_library(remote_collision SRCS remote_checker.cc
  DEPS vrc::rpc vrc::stream_balancer vrc::collision vrc::scene vrc::model gRPC::grpc++
       absl::status absl::statusor absl::strings)
