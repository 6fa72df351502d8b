# vrc::rpc: the RPC kernel every service and client shares: conversion of the shared proto types
# (convert.h), status mapping at the RPC edge (status.h) and client channels with the project's
# limits (channel.h). With the service folders (collision_service, planner_service,
# machinebox_service) and cmd/, the only code that sees gRPC and the generated protos.
vrc_library(rpc
  SRCS convert.cc status.cc channel.cc process.cc tls.cc authz.cc
  DEPS vrc::proto vrc::cli vrc::scene vrc::model vrc::interpolation vrc::geometry vrc::common gRPC::grpc++
       prometheus-cpp::core yaml-cpp absl::status absl::statusor absl::strings absl::synchronization)
vrc_test(rpc_convert_test SRCS convert_test.cc DEPS vrc::rpc vrc::scene vrc::testing)
add_dependencies(rpc_convert_test vrc_data)
vrc_test(rpc_status_test SRCS status_test.cc DEPS vrc::rpc)
vrc_test(rpc_authz_test SRCS authz_test.cc DEPS vrc::rpc)

# vrc::rpc_server: the bootstrap every server shares (flags, health, reflection, limits, metrics,
# graceful SIGTERM, the accept guard). Links gRPC's reflection plugin, so test clients of
# reflection stay apart.
vrc_library(rpc_server SRCS server.cc accept_guard.cc audit.cc
  DEPS vrc::rpc vrc::cli vrc::metrics vrc::common vrc::proto gRPC::grpc++ gRPC::grpc++_reflection
       prometheus-cpp::core nlohmann_json::nlohmann_json absl::status absl::statusor absl::strings
       absl::time ${CMAKE_DL_LIBS})
vrc_test(rpc_server_test SRCS server_test.cc DEPS vrc::rpc_server vrc::proto)
vrc_test(accept_guard_test SRCS accept_guard_test.cc DEPS vrc::rpc_server vrc::process)
