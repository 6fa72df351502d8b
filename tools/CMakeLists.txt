add_subdirectory(robotgen)
