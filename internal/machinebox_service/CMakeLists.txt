# The machine box service and its client.
# vrc::machinebox_service: MachineBoxServiceImpl (the machine box's service) over a
# machine::MotionController.
vrc_library(machinebox_service SRCS machinebox_service.cc event_queue.cc
  DEPS vrc::rpc vrc::machine vrc::common gRPC::grpc++)
# The box's cycle allocates nothing in steady state: its heap use counted by the binary's own
# malloc (a binary of its own for that), on the controller, the PowerCube group, the virtual bus,
# simulated modules, the metrics observer and the RPC handlers' event queues.
vrc_test(cycle_alloc_test SRCS cycle_alloc_test.cc
  DEPS vrc::machinebox_service vrc::machine_metrics vrc::machine vrc::drives vrc::canbus)

# vrc::machinebox_client: the planner's client of a machine box (state, ExecuteTrajectory,
# paced StreamSetpoints).
vrc_library(machinebox_client SRCS machinebox_client.cc
  DEPS vrc::rpc vrc::common vrc::proto gRPC::grpc++ absl::status absl::statusor absl::strings
       absl::time)
vrc_test(machinebox_client_test SRCS machinebox_client_test.cc DEPS vrc::machinebox_client)
