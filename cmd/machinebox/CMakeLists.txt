add_executable(machinebox main.cc)
target_link_libraries(machinebox PRIVATE vrc::machinebox_service vrc::machine vrc::drives
                      vrc::canbus vrc::rpc_server vrc::metrics vrc::cli vrc::scene vrc::model)
add_dependencies(machinebox vrc_robot_data vrc_data)
