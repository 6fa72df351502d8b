add_subdirectory(hmi)
add_subdirectory(vrcbench)
add_subdirectory(planner)
add_subdirectory(collisiond)
