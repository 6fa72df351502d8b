#include "internal/common/log_rate.h"

#include <gtest/gtest.h>

namespace vrc {
namespace {

TEST(LogRateLimiterTest, OneLinePerIntervalWithTheCountLeftOut) {
  LogRateLimiter limiter(/*interval_ns=*/1000);
  int64_t left_out = -1;
  EXPECT_TRUE(limiter.Allow(0, &left_out));  // the first line, even at time 0
  EXPECT_EQ(left_out, 0);
  EXPECT_FALSE(limiter.Allow(10, &left_out));
  EXPECT_FALSE(limiter.Allow(999, &left_out));
  EXPECT_TRUE(limiter.Allow(1000, &left_out));
  EXPECT_EQ(left_out, 2);
  EXPECT_FALSE(limiter.Allow(1500, &left_out));
  EXPECT_TRUE(limiter.Allow(5000, &left_out));
  EXPECT_EQ(left_out, 1);
}

}  // namespace
}  // namespace vrc
