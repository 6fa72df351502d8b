vrc_library(cli SRCS flags.cc problem.cc plan_command.cc plan_json.cc robot_list.cc
  DEPS vrc::planning vrc::collision vrc::scene vrc::moveit_scene vrc::model nlohmann_json::nlohmann_json absl::strings absl::status absl::statusor)
vrc_test(cli_test SRCS flags_test.cc plan_json_test.cc problem_test.cc robot_list_test.cc DEPS vrc::cli vrc::testing)
add_dependencies(cli_test vrc_data vrc_robot_data)
