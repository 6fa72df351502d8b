# The collision service and its clients.
# vrc::collision_service: CollisionServiceImpl (collisiond's service) over the FCL checker.
vrc_library(collision_service SRCS collision_service.cc
  DEPS vrc::rpc vrc::collision vrc::metrics prometheus-cpp::core gRPC::grpc++)

# vrc::remote_collision: the remote collision checkers (one per paper variant) and the pods they
# ask (CollisionPods, StreamBalancer), behind collision::CollisionChecker.
vrc_library(remote_collision SRCS remote_checker.cc
  DEPS vrc::rpc vrc::collision vrc::scene vrc::model gRPC::grpc++ absl::status absl::statusor
       absl::strings absl::synchronization)
