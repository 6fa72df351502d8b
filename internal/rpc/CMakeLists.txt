# vrc::rpc: proto conversion, status mapping, the services' implementations and the remote
# collision checkers. The only library that sees gRPC and the generated protos.
vrc_library(rpc
  SRCS convert.cc status.cc
  DEPS vrc::proto vrc::scene vrc::model vrc::interpolation vrc::geometry absl::status absl::statusor)
