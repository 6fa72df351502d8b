# vrc::rpc: proto conversion, status mapping, the services' implementations and the remote
# collision checkers. The only library that sees gRPC and the generated protos.
vrc_library(rpc
  SRCS convert.cc status.cc remote_checker.cc
  DEPS vrc::proto vrc::scene vrc::model vrc::interpolation vrc::geometry vrc::collision gRPC::grpc++
       absl::status absl::statusor absl::strings)

# vrc::rpc_server: the bootstrap every server shares (flags, health, reflection, limits, metrics,
# graceful SIGTERM). Links gRPC's reflection plugin, so test clients of reflection stay apart.
vrc_library(rpc_server SRCS server.cc
  DEPS vrc::cli vrc::metrics vrc::common vrc::proto gRPC::grpc++ gRPC::grpc++_reflection absl::status
       absl::statusor absl::strings)
vrc_test(rpc_server_test SRCS server_test.cc DEPS vrc::rpc_server vrc::proto)

# The planner service (planner_service.*) and the PlanRequest/PlanResponse conversion that the
# service and `hmi plan --planner` share (plan_convert.*).
vrc_library(rpc_plan SRCS plan_convert.cc DEPS vrc::rpc vrc::planning)
# vrc::machinebox_client: the planner's client of a machine box (state, ExecuteTrajectory,
# paced StreamSetpoints).
vrc_library(machinebox_client SRCS machinebox_client.cc
  DEPS vrc::rpc vrc::common vrc::proto gRPC::grpc++ absl::status absl::statusor absl::strings
       absl::time)
vrc_test(machinebox_client_test SRCS machinebox_client_test.cc DEPS vrc::machinebox_client)
vrc_library(planner_service SRCS planner_service.cc
  DEPS vrc::rpc_plan vrc::machinebox_client vrc::collision vrc::metrics prometheus-cpp::core
       gRPC::grpc++)
vrc_test(planner_service_test SRCS planner_service_test.cc
  DEPS vrc::planner_service vrc::cli vrc::testing vrc::scene)
add_dependencies(planner_service_test vrc_robot_data vrc_data)

# vrc::collision_service: CollisionServiceImpl (collisiond's service) over the FCL checker.
vrc_library(collision_service SRCS collision_service.cc
  DEPS vrc::rpc vrc::collision vrc::metrics prometheus-cpp::core gRPC::grpc++)

vrc_test(rpc_convert_test SRCS convert_test.cc DEPS vrc::rpc vrc::scene vrc::testing)
add_dependencies(rpc_convert_test vrc_data)
vrc_test(rpc_status_test SRCS status_test.cc DEPS vrc::rpc)

# vrc::machinebox_service: MachineBoxServiceImpl (the machine box's service) over a
# machine::MotionController.
vrc_library(machinebox_service SRCS machinebox_service.cc
  DEPS vrc::rpc vrc::machine gRPC::grpc++)
