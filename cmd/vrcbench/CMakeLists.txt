add_executable(vrcbench main.cc setpoints.cc elasticity.cc mbm.cc robots.cc)
target_link_libraries(vrcbench PRIVATE vrc::cli vrc::collision vrc::planning vrc::peers vrc::rpc
                      vrc::remote_collision vrc::metrics_client vrc::plot vrc::process
                      vrc::statistics vrc::plan_convert vrc::proto gRPC::grpc++ absl::time)
# vrcbench setpoints starts the machine box beside it, elasticity the collision pods, robots the
# pods and a planner.
add_dependencies(vrcbench machinebox collisiond planner)
