# Joint-space interpolation (PTP, path timing, trajectory checks) needs only model::JointLimits;
# LIN/CIRC need the robot model (FK, IK). vrc::interpolation is the full library.
vrc_library(interpolation_core SRCS trajectory.cc ptp.cc
  DEPS vrc::common Eigen3::Eigen absl::status absl::statusor absl::strings absl::span)
vrc_library(interpolation SRCS cartesian.cc
  DEPS vrc::interpolation_core vrc::model vrc::common absl::status absl::statusor absl::strings)
vrc_test(interpolation_test SRCS ptp_test.cc cartesian_test.cc DEPS vrc::interpolation)
