# The planner service and what its clients share with it.
# vrc::plan_convert: the PlanRequest/PlanResponse conversion that the service and
# `hmi plan --planner` share.
vrc_library(plan_convert SRCS plan_convert.cc DEPS vrc::rpc vrc::planning)

# vrc::planner_service: PlannerServiceImpl (the planner's service).
vrc_library(planner_service SRCS planner_service.cc
  DEPS vrc::plan_convert vrc::machinebox_client vrc::collision vrc::metrics prometheus-cpp::core
       gRPC::grpc++)
vrc_test(planner_service_test SRCS planner_service_test.cc
  DEPS vrc::planner_service vrc::cli vrc::testing vrc::scene)
add_dependencies(planner_service_test vrc_robot_data vrc_data)
