add_executable(hmi main.cc execute_command.cc)
target_link_libraries(hmi PRIVATE vrc::cli vrc::collision vrc::planning)
# hmi plan --planner and hmi status: gRPC clients of the planner, collisiond and grpc.health.v1.
target_link_libraries(hmi PRIVATE vrc::plan_convert vrc::machinebox_client vrc::rpc vrc::proto gRPC::grpc++)
