// CheckStartMatches: the planner's refusal of a start that is not where the arm is. (The client's
// calls to a real box are covered end to end by tests/chain_e2e_test.cc.)
#include "internal/machinebox_service/machinebox_client.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace vrc::rpc {
namespace {

using ::testing::HasSubstr;

TEST(CheckStartMatchesTest, WithinTheToleranceIsOk) {
  const std::vector<double> measured = {0.1, -0.2, 0.3};
  const std::vector<double> requested = {0.104, -0.196, 0.3};
  EXPECT_TRUE(CheckStartMatches(requested, measured, {"a1", "a2", "a3"}).ok());
}

TEST(CheckStartMatchesTest, BeyondTheToleranceNamesTheJointAndBothValues) {
  const std::vector<double> measured = {0.1, -0.2, 0.3};
  const std::vector<double> requested = {0.1, -0.21, 0.3};
  const absl::Status s = CheckStartMatches(requested, measured, {"a1", "a2", "a3"});
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("start joint 'a2' = -0.21 but the arm is at -0.2"));
  EXPECT_THAT(s.message(), HasSubstr("start tolerance 0.005"));
}

TEST(CheckStartMatchesTest, NaNIsRefusedAndUnnamedJointsGetTheirIndex) {
  const std::vector<double> measured = {0.1, -0.2};
  const std::vector<double> requested = {0.1, std::nan("")};
  const absl::Status s = CheckStartMatches(requested, measured, {});
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(s.message(), HasSubstr("start joint 1 = nan"));
}

TEST(CheckStartMatchesTest, ADifferentJointCountIsInvalidArgument) {
  const std::vector<double> measured = {0.1, -0.2};
  const std::vector<double> requested = {0.1};
  const absl::Status s = CheckStartMatches(requested, measured, {"a1", "a2"});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("start has 1 joint values, the machine box reports 2"));
}

}  // namespace
}  // namespace vrc::rpc
