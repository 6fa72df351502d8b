add_executable(machinebox main.cc)
target_link_libraries(machinebox PRIVATE vrc::machinebox_service vrc::machine vrc::machine_metrics vrc::drives
                      vrc::canbus vrc::rpc_server vrc::cli vrc::scene vrc::model)
add_dependencies(machinebox vrc_robot_data vrc_data)
