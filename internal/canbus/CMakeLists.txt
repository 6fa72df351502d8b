# vrc::canbus (see the headers in this directory).
vrc_library(canbus SRCS can_bus.cc candump.cc virtual_bus.cc socketcan_bus.cc counting_bus.cc
  DEPS vrc::common absl::status absl::statusor absl::strings absl::str_format absl::time)
vrc_test(canbus_test SRCS can_bus_test.cc candump_test.cc virtual_bus_test.cc socketcan_bus_test.cc
  counting_bus_test.cc
  DEPS vrc::canbus)
