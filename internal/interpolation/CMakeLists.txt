vrc_library(interpolation SRCS trajectory.cc ptp.cc cartesian.cc
  DEPS vrc::model vrc::common absl::status absl::statusor absl::strings)
vrc_test(interpolation_test SRCS ptp_test.cc cartesian_test.cc DEPS vrc::interpolation)
