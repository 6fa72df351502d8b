vrc_library(planning SRCS chain_kinematics.cc rrt.cc planner.cc
  DEPS vrc::collision vrc::interpolation vrc::model vrc::common nanoflann::nanoflann absl::status absl::statusor absl::strings)
vrc_test(planning_test SRCS rrt_test.cc DEPS vrc::planning vrc::testing)
