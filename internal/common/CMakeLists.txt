vrc_library(common SRCS check.cc clock.cc cpu_clock.cc file.cc quote.cc sha256.cc
  DEPS absl::status absl::statusor absl::strings absl::base OpenSSL::Crypto)
vrc_test(common_test SRCS log_rate_test.cc quote_test.cc sha256_test.cc mutex_test.cc DEPS vrc::common absl::base)
