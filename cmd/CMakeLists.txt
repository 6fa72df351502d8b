add_subdirectory(hmi)
add_subdirectory(vrcbench)
