add_executable(hmi main.cc)
target_link_libraries(hmi PRIVATE vrc::cli vrc::collision vrc::planning)
