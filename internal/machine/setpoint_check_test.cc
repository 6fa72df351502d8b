#include "internal/machine/setpoint_check.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

namespace vrc::machine {
namespace {

using ::testing::HasSubstr;

const std::vector<model::JointLimits> kLimits = {{-2, 2, 1, 2}, {-1, 1, 0.5, 4}};
const std::vector<std::string> kNames = {"a1", "a2"};
const StepCheckOptions kOptions{0.025, 0.01};

Eigen::VectorXd V(double a, double b) { return Eigen::Vector2d(a, b); }

void ExpectRefused(const Eigen::VectorXd& q, const CommandHistory* h, const std::string& substr) {
  const absl::Status s = CheckStep(q, h, kLimits, kNames, kOptions);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(s.message(), HasSubstr(substr));
}

TEST(CheckStepTest, PositionOnlyWithoutHistory) {
  EXPECT_TRUE(CheckStep(V(1.9, -0.9), nullptr, kLimits, kNames, kOptions).ok());
  ExpectRefused(V(2.1, 0), nullptr, "joint 'a1' position 2.1 outside [-2, 2]");
  ExpectRefused(V(0, std::nan("")), nullptr, "joint 'a2' position nan is not finite");
  ExpectRefused(Eigen::VectorXd::Zero(3), nullptr, "setpoint has 3 joints, expected 2");
}

TEST(CheckStepTest, VelocityAndAccelerationFromTheHistory) {
  const CommandHistory rest{V(0, 0), V(0, 0)};
  // a1 may gain 2 * 0.025 = 0.05 rad/s in a cycle from rest: a step of 0.05 * 0.025.
  EXPECT_TRUE(CheckStep(V(0.00125, 0), &rest, kLimits, kNames, kOptions).ok());
  ExpectRefused(V(0.0015, 0), &rest, "joint 'a1' acceleration 2.4 exceeds limit 2");
  // Cruising at 1 rad/s is fine, 1.02 is over the 1 % tolerance.
  const CommandHistory cruising{V(0, 0), V(1.0, 0)};
  EXPECT_TRUE(CheckStep(V(0.025, 0), &cruising, kLimits, kNames, kOptions).ok());
  const CommandHistory fast{V(0, 0), V(1.02, 0)};
  ExpectRefused(V(0.0255, 0), &fast,
                "joint 'a1' velocity 1.02 exceeds limit 1 (step 0.0255 in 0.025 s)");
  // Within the tolerance: 1.005 rad/s.
  const CommandHistory near{V(0, 0), V(1.005, 0)};
  EXPECT_TRUE(CheckStep(V(0.025125, 0), &near, kLimits, kNames, kOptions).ok());
}

TEST(BrakeStepTest, StopsAlongTheDirectionWithinTheAccelerationLimits) {
  CommandHistory h{V(0, 0), V(1.0, 0.5)};
  const double dt = 0.025;
  int cycles = 0;
  while (!(h.v.array() == 0).all()) {
    const Eigen::VectorXd q = BrakeStep(h, kLimits, dt);
    ASSERT_TRUE(CheckStep(q, &h, kLimits, kNames, StepCheckOptions{dt, 1e-9}).ok())
        << CheckStep(q, &h, kLimits, kNames, StepCheckOptions{dt, 1e-9});
    const Eigen::VectorXd v = (q - h.q) / dt;
    // Same direction: v stays parallel to (1, 0.5).
    EXPECT_NEAR(v[1], 0.5 * v[0], 1e-12);
    h = Advance(&h, q, dt);
    ASSERT_LT(++cycles, 1000);
  }
  // a1 brakes from 1 rad/s at 2 rad/s^2: 0.5 s = 20 cycles.
  EXPECT_EQ(cycles, 20);
  EXPECT_NEAR(h.q[0], 0.25 - 0.5 * 2 * 0.025 * 0.025 * 20, 1e-9);  // v^2/(2a) - discretisation
}

TEST(AtRestTest, AnyNonZeroVelocityMoves) {
  EXPECT_TRUE(AtRest(CommandHistory{V(1, 2), V(0, 0)}));
  EXPECT_FALSE(AtRest(CommandHistory{V(1, 2), V(0, -1e-12)}));
}

TEST(CheckStartPositionTest, NamesTheFirstJointOutsideTheTolerance) {
  EXPECT_TRUE(CheckStartPosition(V(0.3, 0.1), V(0.304, 0.096), kNames, 0.005, "stream").ok());
  const absl::Status s = CheckStartPosition(V(0.3, 0.3), V(0.3, 0.1), kNames, 0.005, "trajectory");
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition) << s;
  EXPECT_EQ(s.message(),
            "joint 'a2': trajectory starts at 0.3 but the measured position is 0.1 (start "
            "tolerance 0.005)");
}

}  // namespace
}  // namespace vrc::machine
