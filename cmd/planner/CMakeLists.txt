add_executable(planner main.cc)
target_link_libraries(planner PRIVATE vrc::planner_service vrc::remote_collision vrc::rpc vrc::rpc_server vrc::cli
                      vrc::collision vrc::scene vrc::model)
