# vrc::rpc: proto conversion, status mapping, the services' implementations and the remote
# collision checkers. The only library that sees gRPC and the generated protos.
vrc_library(rpc
  SRCS convert.cc status.cc remote_checker.cc
  DEPS vrc::proto vrc::scene vrc::model vrc::interpolation vrc::geometry vrc::collision gRPC::grpc++
       absl::status absl::statusor absl::strings)

# vrc::rpc_server: the bootstrap every server shares (flags, health, reflection, limits, metrics,
# graceful SIGTERM). Links gRPC's reflection plugin, so test clients of reflection stay apart.
vrc_library(rpc_server SRCS server.cc
  DEPS vrc::cli vrc::metrics vrc::common gRPC::grpc++ gRPC::grpc++_reflection absl::status absl::statusor absl::strings)
