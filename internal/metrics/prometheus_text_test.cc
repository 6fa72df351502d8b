#include "internal/metrics/prometheus_text.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <limits>
#include <vector>

namespace vrc::metrics {
namespace {

using ::testing::HasSubstr;

// As prometheus-cpp writes a page (an excerpt of the machine box's).
constexpr char kPage[] =
    R"(# HELP vrc_machinebox_cycle_jitter_seconds cycle wake-up minus its slot time
# TYPE vrc_machinebox_cycle_jitter_seconds histogram
vrc_machinebox_cycle_jitter_seconds_count 12
vrc_machinebox_cycle_jitter_seconds_sum 0.0042
vrc_machinebox_cycle_jitter_seconds_bucket{le="0.0001"} 3
vrc_machinebox_cycle_jitter_seconds_bucket{le="0.0005"} 11
vrc_machinebox_cycle_jitter_seconds_bucket{le="+Inf"} 12
# HELP vrc_machinebox_missed_cycles_total cycle slots skipped (overruns)
# TYPE vrc_machinebox_missed_cycles_total counter
vrc_machinebox_missed_cycles_total 2
vrc_machinebox_missed_cycles_total_extra 99
)";

TEST(ParseHistogramTest, ReadsBucketsCountAndSum) {
  absl::StatusOr<statistics::BucketHistogram> h =
      ParseHistogram(kPage, "vrc_machinebox_cycle_jitter_seconds");
  ASSERT_TRUE(h.ok()) << h.status();
  EXPECT_EQ(h->le, (std::vector<double>{0.0001, 0.0005, std::numeric_limits<double>::infinity()}));
  EXPECT_EQ(h->cumulative, (std::vector<double>{3, 11, 12}));
  EXPECT_EQ(h->count, 12);
  EXPECT_DOUBLE_EQ(h->sum, 0.0042);
}

TEST(ParseHistogramTest, AMissingHistogramIsNotFoundNamingIt) {
  absl::StatusOr<statistics::BucketHistogram> h = ParseHistogram(kPage, "vrc_no_such_seconds");
  EXPECT_EQ(h.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(h.status().message(), HasSubstr("'vrc_no_such_seconds'"));
}

TEST(ParseSampleTest, ReadsTheExactNameOnly) {
  absl::StatusOr<double> v = ParseSample(kPage, "vrc_machinebox_missed_cycles_total");
  ASSERT_TRUE(v.ok()) << v.status();
  EXPECT_EQ(*v, 2);  // not the _extra sample, not the HELP line
  absl::StatusOr<double> missing = ParseSample(kPage, "vrc_machinebox_missed");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("'vrc_machinebox_missed'"));
}

}  // namespace
}  // namespace vrc::metrics
