# vrc::machine: the machine box's motion controller (see motion_controller.h). It commands the
# drives only through internal/drives/drive_group.h, a header-only interface, so it does not link
# vrc::drives (the PowerCube implementation); the daemon links both.
vrc_library(machine
  SRCS machine_config.cc module_map.cc control_lease.cc setpoint_check.cc setpoint_stream.cc
       drive_supervisor.cc trajectory_player.cc cycle_thread.cc motion_controller.cc
  DEPS vrc::interpolation_core vrc::model vrc::common Eigen3::Eigen Threads::Threads
       absl::core_headers absl::status absl::statusor absl::strings absl::str_format absl::span
       absl::time)
vrc_test(machine_test
  SRCS machine_config_test.cc module_map_test.cc control_lease_test.cc setpoint_check_test.cc
       setpoint_stream_test.cc drive_supervisor_test.cc
       trajectory_player_test.cc cycle_thread_test.cc motion_controller_test.cc
  DEPS vrc::machine)
# vrc::machine_metrics: the box's Prometheus metrics, an observer of the controller.
vrc_library(machine_metrics SRCS machine_metrics.cc
  DEPS vrc::machine vrc::canbus vrc::metrics prometheus-cpp::core)
vrc_test(machine_metrics_test SRCS machine_metrics_test.cc
  DEPS vrc::machine_metrics)
# On the real PowerCube DriveGroup and simulated modules.
vrc_test(machine_drives_test SRCS machine_drives_test.cc DEPS vrc::machine vrc::drives vrc::canbus)
