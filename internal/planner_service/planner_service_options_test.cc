// ValidatePlannerServiceOptions: the planner's flags refused with the texts `planner` prints.
#include <gtest/gtest.h>

#include <cmath>

#include "internal/planner_service/planner_service.h"

namespace vrc::rpc {
namespace {

TEST(PlannerServiceOptionsTest, TheDefaultsAreValid) {
  EXPECT_TRUE(ValidatePlannerServiceOptions(PlannerServiceOptions{}).ok());
}

TEST(PlannerServiceOptionsTest, BadValuesNameTheFlagInTheOrderMainChecksThem) {
  PlannerServiceOptions options;
  options.padding_m = -1;
  EXPECT_EQ(ValidatePlannerServiceOptions(options),
            absl::InvalidArgumentError("--padding must be >= 0, got -1"));
  options.padding_m = std::nan("");
  EXPECT_EQ(ValidatePlannerServiceOptions(options).code(), absl::StatusCode::kInvalidArgument);
  options.stream_lead_cycles = -3;
  EXPECT_EQ(ValidatePlannerServiceOptions(options),
            absl::InvalidArgumentError("--stream-lead-cycles -3 must be >= 1"));
  options.progress_every = 0;
  EXPECT_EQ(ValidatePlannerServiceOptions(options),
            absl::InvalidArgumentError("--progress-every must be >= 1"));
}

}  // namespace
}  // namespace vrc::rpc
