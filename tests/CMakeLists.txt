vrc_test(hmi_plan_test SRCS hmi_plan_test.cc
  DEPS vrc::collision vrc::scene vrc::model vrc::planning nlohmann_json::nlohmann_json)
add_dependencies(hmi_plan_test hmi vrc_robot_data vrc_data)
