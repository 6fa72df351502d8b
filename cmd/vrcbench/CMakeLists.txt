add_executable(vrcbench main.cc)
target_link_libraries(vrcbench PRIVATE vrc::cli vrc::collision vrc::planning vrc::peers vrc::rpc
                      vrc::testing)
