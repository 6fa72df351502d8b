# vrc::drives (see the headers in this directory): the PowerCube protocol, a DriveGroup over it,
# and simulated PowerCube modules for the virtual CAN bus.
vrc_library(drives SRCS powercube_protocol.cc powercube_group.cc simulated_powercube.cc
  DEPS vrc::canbus vrc::common absl::status absl::statusor absl::strings absl::str_format
       absl::time absl::synchronization absl::function_ref)
vrc_test(drives_test
  SRCS powercube_protocol_test.cc simulated_powercube_test.cc powercube_group_test.cc
  DEPS vrc::drives)
