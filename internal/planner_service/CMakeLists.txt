# The planner service and what its clients share with it.
# vrc::plan_convert: the PlanRequest/PlanResponse conversion that the service and
# `hmi plan --planner` share.
vrc_library(plan_convert SRCS plan_convert.cc DEPS vrc::rpc vrc::planning)

# vrc::planning_session: the planner's work for a request without gRPC (wait for the machine box,
# check hashes, pick the scene and the checker, plan, count, execute), the in-process checker
# factory and the planner's metrics. Sees neither gRPC nor the generated protos.
vrc_library(planning_session SRCS planning_session.cc checker_factory.cc planner_metrics.cc cell.cc
  DEPS vrc::planning vrc::collision vrc::scene vrc::model vrc::interpolation vrc::metrics
       vrc::common prometheus-cpp::core absl::status absl::statusor absl::strings absl::time
       absl::span)
vrc_test(planning_session_test SRCS planning_session_test.cc cell_test.cc
  DEPS vrc::planning_session vrc::testing)

# vrc::planner_service: PlannerServiceImpl (the planner's service) over the session, and the
# session's machine box port over the gRPC client.
vrc_library(planner_service SRCS planner_service.cc machinebox_adapter.cc
  DEPS vrc::planning_session vrc::plan_convert vrc::machinebox_client vrc::rpc gRPC::grpc++)
vrc_test(planner_service_test SRCS planner_service_test.cc planner_service_robots_test.cc
  DEPS vrc::planner_service vrc::cli vrc::testing vrc::scene)
add_dependencies(planner_service_test vrc_robot_data vrc_data)
vrc_test(machinebox_adapter_test SRCS machinebox_adapter_test.cc DEPS vrc::planner_service)
vrc_test(planner_service_options_test SRCS planner_service_options_test.cc
  DEPS vrc::planner_service)
# The shared cell's cross-check of two trajectories (not a test: build/bin/cell_benchmark).
add_executable(cell_benchmark cell_benchmark.cc)
target_link_libraries(cell_benchmark PRIVATE vrc::planning_session vrc::testing benchmark::benchmark)
add_dependencies(cell_benchmark vrc_robot_data vrc_data)
