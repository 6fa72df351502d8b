vrc_library(geometry SRCS geometry.cc DEPS vrc::common Eigen3::Eigen assimp::assimp absl::status absl::statusor absl::strings)
vrc_test(geometry_test SRCS geometry_test.cc DEPS vrc::geometry)
