vrc_library(model SRCS robot_model.cc srdf.cc DEPS PkgConfig::tinyxml vrc::geometry vrc::common urdfdom::urdfdom_model yaml-cpp absl::status absl::statusor absl::strings)
vrc_test(model_test SRCS robot_model_test.cc srdf_test.cc srdf_model_test.cc robot_package_test.cc DEPS vrc::model vrc::testing)
