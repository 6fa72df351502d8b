#include "internal/statistics/statistics.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace vrc::statistics {
namespace {

using ::testing::HasSubstr;

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(MeanAndSdTest, SampleStandardDeviation) {
  const MeanSd s = MeanAndSd(std::vector<double>{2, 4, 4, 4, 5, 5, 7, 9});
  EXPECT_DOUBLE_EQ(s.mean, 5);
  EXPECT_DOUBLE_EQ(s.sd, std::sqrt(32.0 / 7));  // n - 1, not the population's n
}

TEST(MeanAndSdTest, EmptyAndSingle) {
  EXPECT_EQ(MeanAndSd({}).mean, 0);
  EXPECT_EQ(MeanAndSd({}).sd, 0);
  const MeanSd one = MeanAndSd(std::vector<double>{3.5});
  EXPECT_EQ(one.mean, 3.5);
  EXPECT_EQ(one.sd, 0);
}

TEST(MedianTest, OddEvenAndEmpty) {
  EXPECT_EQ(Median(std::vector<double>{5, 1, 3}), 3);
  EXPECT_EQ(Median(std::vector<double>{4, 1, 3, 2}), 2.5);
  EXPECT_EQ(Median({}), 0);
}

TEST(NearestRankQuantileTest, RanksOfTenSamples) {
  const std::vector<double> v = {10, 9, 8, 7, 6, 5, 4, 3, 2, 1};  // unsorted on purpose
  EXPECT_EQ(NearestRankQuantile(v, 0.5), 5);                      // ceil(5) = 5th smallest
  EXPECT_EQ(NearestRankQuantile(v, 0.51), 6);                     // ceil(5.1) = 6th
  EXPECT_EQ(NearestRankQuantile(v, 0.99), 10);
  EXPECT_EQ(NearestRankQuantile(v, 0), 1);
  EXPECT_EQ(NearestRankQuantile(v, 1), 10);
  EXPECT_EQ(NearestRankQuantile(v, 2), 10);
  EXPECT_EQ(NearestRankQuantile({}, 0.5), 0);
}

BucketHistogram Histogram(std::vector<double> cumulative) {
  BucketHistogram h;
  h.le = {0.001, 0.002, 0.005, kInf};
  h.cumulative = std::move(cumulative);
  h.count = h.cumulative.back();
  return h;
}

TEST(BucketQuantileTest, InterpolatesWithinTheBucketOfTheRank) {
  const BucketHistogram h = Histogram({0, 10, 10, 10});
  // All ten in (0.001, 0.002]: the median halfway through that bucket.
  EXPECT_DOUBLE_EQ(BucketQuantile(h, 0.5), 0.0015);
  EXPECT_DOUBLE_EQ(BucketQuantile(h, 1), 0.002);
  EXPECT_DOUBLE_EQ(BucketMaxBound(h), 0.002);
}

TEST(BucketQuantileTest, TheInfBucketGivesItsLowerBound) {
  const BucketHistogram h = Histogram({0, 0, 1, 2});
  EXPECT_DOUBLE_EQ(BucketQuantile(h, 0.99), 0.005);
  EXPECT_EQ(BucketMaxBound(h), kInf);
}

TEST(BucketQuantileTest, EmptyHistogramIsZero) {
  const BucketHistogram h = Histogram({0, 0, 0, 0});
  EXPECT_EQ(BucketQuantile(h, 0.5), 0);
  EXPECT_EQ(BucketMaxBound(h), 0);
  EXPECT_EQ(BucketQuantile(BucketHistogram{}, 0.5), 0);
}

TEST(DifferenceTest, SubtractsBucketByBucket) {
  BucketHistogram before = Histogram({1, 2, 3, 3});
  before.sum = 0.004;
  BucketHistogram after = Histogram({1, 5, 9, 10});
  after.sum = 0.03;
  absl::StatusOr<BucketHistogram> d = Difference(after, before);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ(d->cumulative, (std::vector<double>{0, 3, 6, 7}));
  EXPECT_EQ(d->count, 7);
  EXPECT_DOUBLE_EQ(d->sum, 0.026);
}

TEST(DifferenceTest, RefusesDifferentLayouts) {
  BucketHistogram other = Histogram({1, 2, 3, 3});
  other.le.pop_back();
  other.cumulative.pop_back();
  absl::StatusOr<BucketHistogram> d = Difference(Histogram({1, 2, 3, 3}), other);
  EXPECT_EQ(d.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(d.status().message(), HasSubstr("4 and 3 bounds"));
}

}  // namespace
}  // namespace vrc::statistics
