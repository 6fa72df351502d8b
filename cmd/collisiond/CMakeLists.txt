add_executable(collisiond main.cc)
target_link_libraries(collisiond PRIVATE vrc::collision_service vrc::rpc_server vrc::cli vrc::scene)
add_dependencies(collisiond vrc_robot_data vrc_data)
