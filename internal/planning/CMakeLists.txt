vrc_library(planning SRCS chain_kinematics.cc rrt.cc connect.cc planner.cc
  DEPS vrc::collision vrc::interpolation vrc::model vrc::common nanoflann::nanoflann absl::flat_hash_map absl::flat_hash_set absl::int128 absl::status absl::statusor absl::strings)
vrc_test(planning_test SRCS rrt_test.cc connect_test.cc DEPS vrc::planning vrc::testing)
add_dependencies(planning_test vrc_robot_data vrc_data)  # the Pick & Place case loads the bundled cell
