vrc_library(scene SRCS scene.cc scenario.cc yaml_errors.cc DEPS vrc::geometry vrc::common yaml-cpp absl::status absl::statusor absl::strings)
vrc_test(scene_test SRCS scene_test.cc scenario_test.cc DEPS vrc::scene)
# MoveIt's PlanningScene / MotionPlanRequest YAML. Its own target: it needs the robot model (to
# split joint values), which the plain scene format does not.
vrc_library(moveit_scene SRCS moveit_scene.cc DEPS vrc::scene vrc::model vrc::common yaml-cpp absl::status absl::statusor absl::strings)
vrc_test(moveit_scene_test SRCS moveit_scene_test.cc DEPS vrc::moveit_scene)
