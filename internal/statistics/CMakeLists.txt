# vrc::statistics: summary statistics of bench samples and of bucket histograms.
vrc_library(statistics SRCS statistics.cc DEPS absl::status absl::statusor absl::strings absl::span)
vrc_test(statistics_test SRCS statistics_test.cc DEPS vrc::statistics)
