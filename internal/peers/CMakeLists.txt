vrc_library(peers SRCS ompl_planner.cc
  DEPS vrc::planning vrc::collision vrc::model ${OMPL_LIBRARIES} absl::status absl::statusor absl::strings)
target_include_directories(vrc_peers SYSTEM PUBLIC ${OMPL_INCLUDE_DIRS})
